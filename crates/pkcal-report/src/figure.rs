//! A figure as data: what is drawn, independent of the backend, so tests can check the
//! series, the points and the axis ranges before anything is rendered.

/// How a series is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SeriesStyle {
    /// A polyline.
    Line,
    /// A dashed polyline (reference levels such as the instrument's noise).
    Dashed,
    /// Markers.
    Points,
    /// A closed outline (the workspace boundary).
    Outline,
}

/// A named set of points.
#[derive(Debug, Clone, PartialEq)]
pub struct Series {
    /// The legend entry.
    pub name: String,
    /// The points, in axis units.
    pub points: Vec<(f64, f64)>,
    /// How it is drawn.
    pub style: SeriesStyle,
    /// Colour as RGB.
    pub color: (u8, u8, u8),
}

/// A heat map on a rectilinear grid of cells.
#[derive(Debug, Clone, PartialEq)]
pub struct Heat {
    /// Cell centres along x.
    pub xs: Vec<f64>,
    /// Cell centres along y.
    pub ys: Vec<f64>,
    /// Values, row by row (x fastest); `None` for cells outside the workspace.
    pub values: Vec<Option<f64>>,
    /// The colour bar's label, with its unit.
    pub label: String,
    /// Values at scattered points, drawn as coloured discs on the same scale.
    pub points: Vec<((f64, f64), f64)>,
    /// The colour scale's smallest span, in the label's unit (0: the data's own range): a
    /// field that is zero up to rounding is drawn as one colour on a scale of this span,
    /// not as its rounding noise magnified.
    pub floor: f64,
}

impl Heat {
    /// The colour scale: the smallest and largest value present, widened about their
    /// middle to [`Heat::floor`].
    #[must_use]
    pub fn range(&self) -> (f64, f64) {
        let (lo, hi) = self
            .values
            .iter()
            .flatten()
            .chain(self.points.iter().map(|(_, v)| v))
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(*v), hi.max(*v))
            });
        if hi - lo < self.floor {
            let mid = 0.5 * (lo + hi);
            (mid - 0.5 * self.floor, mid + 0.5 * self.floor)
        } else {
            (lo, hi)
        }
    }
}

/// A figure: axes, series, and optionally a heat map and arrows.
#[derive(Debug, Clone, PartialEq)]
pub struct Figure {
    /// Title.
    pub title: String,
    /// x axis label, with its unit.
    pub x_label: String,
    /// y axis label, with its unit.
    pub y_label: String,
    /// x axis range.
    pub x_range: (f64, f64),
    /// y axis range.
    pub y_range: (f64, f64),
    /// Logarithmic y axis.
    pub log_y: bool,
    /// The series.
    pub series: Vec<Series>,
    /// A heat map under the series.
    pub heat: Option<Heat>,
    /// Arrows (from, vector), in axis units, drawn over the heat map.
    pub arrows: Vec<((f64, f64), (f64, f64))>,
    /// What one arrow length means, for the legend (e.g. "arrows: 1 mm = 20 µm").
    pub arrow_note: Option<String>,
    /// The arrows' colour as RGB (white over a heat map, the default).
    pub arrow_colour: (u8, u8, u8),
}

impl Figure {
    /// An empty figure with labels; ranges are fitted to the data by [`Figure::fit`].
    #[must_use]
    pub fn new(title: impl Into<String>, x_label: impl Into<String>, y_label: impl Into<String>) -> Self {
        Self {
            title: title.into(),
            x_label: x_label.into(),
            y_label: y_label.into(),
            x_range: (0.0, 1.0),
            y_range: (0.0, 1.0),
            log_y: false,
            series: Vec::new(),
            heat: None,
            arrows: Vec::new(),
            arrow_note: None,
            arrow_colour: (255, 255, 255),
        }
    }

    /// Sets the axis ranges to contain every point, heat cell and arrow, with a margin
    /// (on a log axis, a factor).
    #[must_use]
    pub fn fit(mut self) -> Self {
        let mut xs: Vec<f64> = Vec::new();
        let mut ys: Vec<f64> = Vec::new();
        for s in &self.series {
            for (x, y) in &s.points {
                xs.push(*x);
                ys.push(*y);
            }
        }
        if let Some(h) = &self.heat {
            xs.extend(&h.xs);
            ys.extend(&h.ys);
            xs.extend(h.points.iter().map(|(p, _)| p.0));
            ys.extend(h.points.iter().map(|(p, _)| p.1));
        }
        for ((x, y), (dx, dy)) in &self.arrows {
            xs.extend([*x, x + dx]);
            ys.extend([*y, y + dy]);
        }
        let finite = |v: &[f64], positive: bool| {
            v.iter()
                .filter(|x| x.is_finite() && (!positive || **x > 0.0))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                    (lo.min(*x), hi.max(*x))
                })
        };
        let (x0, x1) = finite(&xs, false);
        if x0.is_finite() {
            let pad = ((x1 - x0) * 0.05).max(1e-9);
            self.x_range = (x0 - pad, x1 + pad);
        }
        let (y0, y1) = finite(&ys, self.log_y);
        if y0.is_finite() {
            self.y_range = if self.log_y {
                (y0 / 2.0, y1 * 2.0)
            } else {
                let pad = ((y1 - y0) * 0.05).max(1e-9);
                (y0 - pad, y1 + pad)
            };
        }
        self
    }

    /// Number of points over all series.
    #[must_use]
    pub fn point_count(&self) -> usize {
        self.series.iter().map(|s| s.points.len()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fitted_ranges_contain_the_data() {
        let mut f = Figure::new("t", "x", "y");
        f.series.push(Series {
            name: "a".into(),
            points: vec![(1.0, 5.0), (3.0, -2.0)],
            style: SeriesStyle::Line,
            color: (0, 0, 0),
        });
        let f = f.fit();
        assert!(f.x_range.0 < 1.0 && f.x_range.1 > 3.0);
        assert!(f.y_range.0 < -2.0 && f.y_range.1 > 5.0);
        let mut g = Figure::new("t", "x", "y");
        g.log_y = true;
        g.series.push(Series {
            name: "a".into(),
            points: vec![(0.0, 1e-3), (1.0, 10.0), (2.0, 0.0)],
            style: SeriesStyle::Line,
            color: (0, 0, 0),
        });
        let g = g.fit();
        assert!(g.y_range.0 > 0.0 && g.y_range.0 < 1e-3 && g.y_range.1 > 10.0);
        assert_eq!(g.point_count(), 3);
    }
}

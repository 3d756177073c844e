//! Rendering figures with plotters: SVG into a string (for the report and `plot`), PNG
//! into a file. PNG text uses DejaVu Sans, embedded in the binary and registered with
//! plotters' ab_glyph text renderer, so it renders on a machine without system fonts.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::coord::ranged1d::{AsRangedCoord, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;

use crate::figure::{Figure, SeriesStyle};

/// Why a figure cannot be rendered.
#[derive(Debug, thiserror::Error)]
#[error("cannot draw the figure `{figure}`: {message}")]
pub struct RenderError {
    /// The figure's title.
    pub figure: String,
    /// The backend's message.
    pub message: String,
}

static FONT: Once = Once::new();

/// Registers the embedded DejaVu Sans as plotters' sans-serif font (once).
fn register_font() {
    FONT.call_once(|| {
        // The font is compiled in and valid; a failure would only leave text unrendered.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular());
    });
}

/// A colour map from 0 to 1: dark blue → teal → yellow (perceptually ordered, prints in
/// grey as a ramp).
#[must_use]
pub fn colour(t: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 } * 4.0;
    let k = (t.floor() as usize).min(3);
    let f = t - k as f64;
    let (a, b) = (STOPS[k], STOPS[k + 1]);
    let mix = |u: f64, v: f64| (u + (v - u) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

fn err<E: std::fmt::Display>(fig: &Figure) -> impl Fn(E) -> RenderError + '_ {
    move |e| RenderError {
        figure: fig.title.clone(),
        message: e.to_string(),
    }
}

/// Draws `fig` on a drawing area.
///
/// # Errors
/// [`RenderError`] with the backend's message.
pub fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, fig: &Figure) -> Result<(), RenderError> {
    register_font();
    root.fill(&WHITE).map_err(err(fig))?;
    let (plot, bar) = if fig.heat.is_some() {
        let (w, _) = root.dim_in_pixel();
        root.split_horizontally(w.saturating_sub(115))
    } else {
        let (w, _) = root.dim_in_pixel();
        root.split_horizontally(w)
    };
    let (x0, x1) = fig.x_range;
    let (y0, y1) = fig.y_range;
    let mut builder = ChartBuilder::on(&plot);
    builder
        .caption(&fig.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(70);
    if fig.log_y {
        let mut chart = builder
            .build_cartesian_2d(x0..x1, (y0..y1).log_scale())
            .map_err(err(fig))?;
        body(&mut chart, fig)?;
    } else {
        let mut chart = builder.build_cartesian_2d(x0..x1, y0..y1).map_err(err(fig))?;
        body(&mut chart, fig)?;
    }
    if let Some(heat) = &fig.heat {
        colour_bar(&bar, heat, fig)?;
    }
    root.present().map_err(err(fig))
}

/// The y axes a figure is drawn on: linear or logarithmic `f64` coordinates.
trait YAxis:
    Ranged<ValueType = f64> + ValueFormatter<f64> + AsRangedCoord<CoordDescType = Self, Value = f64>
{
}

impl<Y> YAxis for Y where
    Y: Ranged<ValueType = f64> + ValueFormatter<f64> + AsRangedCoord<CoordDescType = Y, Value = f64>
{
}

/// A figure's chart: linear x, linear or log y.
type Chart<'a, DB, Y> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>;

fn body<'a, DB: DrawingBackend + 'a, Y: YAxis>(
    chart: &mut Chart<'a, DB, Y>,
    fig: &Figure,
) -> Result<(), RenderError> {
    mesh(chart, fig)?;
    if let Some(heat) = &fig.heat {
        heat_map(chart, heat, fig)?;
    }
    for s in &fig.series {
        series(chart, s, fig)?;
    }
    arrows(chart, fig)?;
    legend(chart, fig)
}

/// The grid and the axes' labels: log axes label their decades as 1e-3, 1e0, ...; linear
/// axes print up to three decimals without trailing zeros.
fn mesh<'a, DB: DrawingBackend + 'a, Y: YAxis>(
    chart: &mut Chart<'a, DB, Y>,
    fig: &Figure,
) -> Result<(), RenderError> {
    let log_label = |v: &f64| format!("{v:.0e}");
    let linear_label = |v: &f64| {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    };
    let y_label: &dyn Fn(&f64) -> String = if fig.log_y { &log_label } else { &linear_label };
    chart
        .configure_mesh()
        .x_desc(&fig.x_label)
        .y_desc(&fig.y_label)
        .y_label_formatter(y_label)
        .x_label_formatter(&linear_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 15))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(err(fig))
}

/// The extent of cell `k` of a heat map's node coordinates `v`: halfway to each
/// neighbour (an edge cell as wide as its inner half; a lone node 1 either side).
fn cell_extent(v: &[f64], k: usize) -> (f64, f64) {
    let left = if k > 0 {
        (v[k] - v[k - 1]) / 2.0
    } else if v.len() > 1 {
        (v[1] - v[0]) / 2.0
    } else {
        1.0
    };
    let right = if k + 1 < v.len() {
        (v[k + 1] - v[k]) / 2.0
    } else {
        left
    };
    (v[k] - left, v[k] + right)
}

/// The heat map's cells (left out where it has no value) and its measured points as discs.
fn heat_map<'a, DB: DrawingBackend + 'a, Y: YAxis>(
    chart: &mut Chart<'a, DB, Y>,
    heat: &crate::figure::Heat,
    fig: &Figure,
) -> Result<(), RenderError> {
    let (lo, hi) = heat.range();
    let span = if hi > lo { hi - lo } else { 1.0 };
    let nx = heat.xs.len();
    let cells = heat.values.iter().enumerate().filter_map(|(k, v)| {
        let v = (*v)?;
        let (xa, xb) = cell_extent(&heat.xs, k % nx);
        let (ya, yb) = cell_extent(&heat.ys, k / nx);
        Some(Rectangle::new(
            [(xa, ya), (xb, yb)],
            colour((v - lo) / span).filled(),
        ))
    });
    chart.draw_series(cells).map_err(err(fig))?;
    let discs = heat
        .points
        .iter()
        .map(|(p, v)| Circle::new(*p, 5, colour((v - lo) / span).filled()));
    chart.draw_series(discs).map_err(err(fig))?;
    Ok(())
}

/// One series in its style, with its legend entry when it has a name (an unnamed
/// outline stays out of the legend). A log axis cannot show zero: such points are left
/// out, not moved.
fn series<'a, DB: DrawingBackend + 'a, Y: YAxis>(
    chart: &mut Chart<'a, DB, Y>,
    s: &crate::figure::Series,
    fig: &Figure,
) -> Result<(), RenderError> {
    let c = RGBColor(s.color.0, s.color.1, s.color.2);
    let style = ShapeStyle::from(&c).stroke_width(2);
    let mut pts: Vec<(f64, f64)> = s
        .points
        .iter()
        .copied()
        .filter(|(_, y)| !fig.log_y || *y > 0.0)
        .collect();
    let anno = match s.style {
        SeriesStyle::Line => chart.draw_series(LineSeries::new(pts, style)),
        SeriesStyle::Dashed => chart.draw_series(DashedLineSeries::new(pts, 8, 5, style)),
        SeriesStyle::Outline => {
            if let Some(&first) = pts.first() {
                pts.push(first);
            }
            chart.draw_series(LineSeries::new(pts, style))
        }
        SeriesStyle::Points => chart.draw_series(pts.into_iter().map(|p| Circle::new(p, 3, c.filled()))),
    }
    .map_err(err(fig))?;
    if !s.name.is_empty() {
        anno.label(&s.name).legend(move |(x, y)| {
            PathElement::new(vec![(x, y), (x + 18, y)], ShapeStyle::from(&c).stroke_width(2))
        });
    }
    Ok(())
}

/// The figure's error vectors: a line from each point with a dot at its head.
fn arrows<'a, DB: DrawingBackend + 'a, Y: YAxis>(
    chart: &mut Chart<'a, DB, Y>,
    fig: &Figure,
) -> Result<(), RenderError> {
    if fig.arrows.is_empty() {
        return Ok(());
    }
    let (r, g, b) = fig.arrow_colour;
    let arrow_colour = RGBColor(r, g, b);
    let lines = fig.arrows.iter().map(|((x, y), (dx, dy))| {
        PathElement::new(
            vec![(*x, *y), (x + dx, y + dy)],
            ShapeStyle::from(&arrow_colour).stroke_width(1),
        )
    });
    chart.draw_series(lines).map_err(err(fig))?;
    let heads = fig
        .arrows
        .iter()
        .map(|((x, y), (dx, dy))| Circle::new((x + dx, y + dy), 2, arrow_colour.filled()));
    chart.draw_series(heads).map_err(err(fig))?;
    Ok(())
}

/// The legend, upper right, when any series has a name.
fn legend<'a, DB: DrawingBackend + 'a, Y: YAxis>(
    chart: &mut Chart<'a, DB, Y>,
    fig: &Figure,
) -> Result<(), RenderError> {
    if fig.series.iter().all(|s| s.name.is_empty()) {
        return Ok(());
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 14))
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err(fig))
}

fn colour_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    heat: &crate::figure::Heat,
    fig: &Figure,
) -> Result<(), RenderError> {
    let (lo, hi) = heat.range();
    let hi = if hi > lo { hi } else { lo + 1.0 };
    // With a floor, ticks carry the digits the span needs (the default keeps one).
    let digits = (1.0 - (hi - lo).log10().floor()).clamp(1.0, 12.0) as usize;
    let tick = move |v: &f64| format!("{v:.digits$}");
    let mut chart = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(56)
        .margin_right(8)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(err(fig))?;
    let mut mesh = chart.configure_mesh();
    mesh.disable_x_mesh()
        .disable_x_axis()
        .y_desc(&heat.label)
        .label_style(("sans-serif", 12))
        .axis_desc_style(("sans-serif", 13));
    if heat.floor > 0.0 {
        mesh.y_label_formatter(&tick);
    }
    mesh.draw().map_err(err(fig))?;
    let n = 64;
    let step = (hi - lo) / f64::from(n);
    chart
        .draw_series((0..n).map(|k| {
            let v = lo + step * f64::from(k);
            Rectangle::new(
                [(0.0, v), (1.0, v + step)],
                colour(f64::from(k) / f64::from(n - 1)).filled(),
            )
        }))
        .map_err(err(fig))?;
    Ok(())
}

/// The figure as an SVG document.
///
/// # Errors
/// [`RenderError`] with the backend's message.
pub fn to_svg(fig: &Figure, size: (u32, u32)) -> Result<String, RenderError> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, size).into_drawing_area();
        draw(&root, fig)?;
    }
    Ok(out)
}

/// Writes the figure as a PNG file.
///
/// # Errors
/// [`RenderError`] with the backend's message.
pub fn to_png(fig: &Figure, size: (u32, u32), path: &Path) -> Result<(), RenderError> {
    let root = BitMapBackend::new(path, size).into_drawing_area();
    draw(&root, fig)
}

/// PNG bytes of the figure (rendered in memory).
///
/// # Errors
/// [`RenderError`] with the backend's message.
pub fn to_rgb(fig: &Figure, size: (u32, u32)) -> Result<Vec<u8>, RenderError> {
    let mut buf = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, size).into_drawing_area();
        draw(&root, fig)?;
    }
    Ok(buf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::figure::{Heat, Series};

    fn sample() -> Figure {
        let mut f = Figure::new("Errors", "x (mm)", "error (µm)");
        f.log_y = true;
        f.series.push(Series {
            name: "before".into(),
            points: (0..41).map(|k| (f64::from(k), 200.0 + f64::from(k))).collect(),
            style: SeriesStyle::Line,
            color: (200, 30, 30),
        });
        f.series.push(Series {
            name: "after".into(),
            points: (0..41)
                .map(|k| (f64::from(k), 0.1 + 0.001 * f64::from(k)))
                .collect(),
            style: SeriesStyle::Line,
            color: (30, 30, 200),
        });
        f.fit()
    }

    #[test]
    fn svg_has_one_polyline_per_series_and_the_labels() {
        let svg = to_svg(&sample(), (800, 500)).expect("renders");
        assert!(svg.starts_with("<svg"), "{}", &svg[..80]);
        // Each series is one polyline of its 41 points in its own colour (plus its legend
        // sample, a short polyline in the same colour); the axes and grid are drawn in other
        // colours.
        let figure = sample();
        let polylines: Vec<&str> = svg.split("<polyline").skip(1).collect();
        for series in &figure.series {
            let (r, g, b) = series.color;
            let colour = format!("#{r:02X}{g:02X}{b:02X}");
            let mine: Vec<&&str> = polylines.iter().filter(|p| p.contains(&colour)).collect();
            let points = |p: &str| {
                p.split("points=\"").nth(1).map_or(0, |v| {
                    v.split('"').next().unwrap_or("").split_whitespace().count()
                })
            };
            assert!(
                mine.iter().any(|p| points(p) == series.points.len()),
                "{}: no polyline of {} points in {colour}",
                series.name,
                series.points.len()
            );
            assert_eq!(
                mine.len(),
                2,
                "{}: {} polylines in {colour}",
                series.name,
                mine.len()
            );
        }
        for text in ["Errors", "x (mm)", "error (µm)", "before", "after"] {
            assert!(svg.contains(text), "{text} missing");
        }
    }

    #[test]
    fn png_text_renders_without_system_fonts() {
        // Render a title on a blank figure and count non-white pixels in the title's band:
        // without a font, text draws nothing.
        let f = Figure::new("Title text", "x", "y");
        let buf = to_rgb(&f, (400, 200)).expect("renders");
        let band: usize = (0..400 * 30).filter(|k| buf[3 * k] < 200).count();
        assert!(band > 50, "{band} dark pixels in the caption band");
    }

    #[test]
    fn heat_maps_draw_a_colour_bar() {
        let mut f = Figure::new("map", "x (mm)", "y (mm)");
        f.heat = Some(Heat {
            xs: vec![0.0, 1.0, 2.0],
            ys: vec![0.0, 1.0],
            values: vec![Some(1.0), Some(2.0), None, Some(4.0), Some(5.0), Some(6.0)],
            label: "|error| (µm)".into(),
            points: vec![],
            floor: 0.0,
        });
        let svg = to_svg(&f.fit(), (600, 400)).expect("renders");
        assert!(svg.contains("|error| (µm)"));
        assert!(svg.matches("<rect").count() >= 5 + 64);
        assert_eq!(colour(0.0), RGBColor(68, 1, 84));
        assert_eq!(colour(1.0), RGBColor(253, 231, 37));
    }

    #[test]
    fn heat_cells_tile_the_axis_halfway_between_nodes() {
        let v = [0.0, 1.0, 3.0, 7.0];
        let cells: Vec<(f64, f64)> = (0..v.len()).map(|k| cell_extent(&v, k)).collect();
        for k in 0..v.len() {
            assert!(cells[k].0 < v[k] && v[k] < cells[k].1, "{cells:?}");
            if k + 1 < v.len() {
                assert_eq!(cells[k].1, cells[k + 1].0, "no gap, no overlap");
                assert_eq!(cells[k].1, 0.5 * (v[k] + v[k + 1]));
            }
        }
        assert_eq!(cells[0], (-0.5, 0.5), "the first as wide as its inner half");
        assert_eq!(cells[3], (5.0, 9.0), "the last as wide as its inner half");
        assert_eq!(cell_extent(&[2.0], 0), (1.0, 3.0), "a lone node: 1 either side");
    }
}

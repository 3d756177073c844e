//! Figures from pkcal's results: the paper's Fig. 3 (workspace), Figs. 5–6 (error along
//! the paths), error maps, and the identifiability of the error parameters.

use pkcal_calib::identify::Analysis;
use pkcal_core::{Geometry, Pose};
use pkcal_sim::{Axis, PathResult};

use crate::figure::{Figure, Heat, Series, SeriesStyle};

/// An arrow: where it starts and its vector, in axis units.
type Arrow = ((f64, f64), (f64, f64));

const RED: (u8, u8, u8) = (200, 40, 40);
const BLUE: (u8, u8, u8) = (30, 90, 200);
const GREY: (u8, u8, u8) = (90, 90, 90);
const GREEN: (u8, u8, u8) = (20, 140, 60);

/// The workspace boundary of a geometry as a closed outline, mm: the lower and upper
/// y limits at each x, s_min + sqrt(l² − (x/3)²) and s_max − sqrt(l² − (x/3)²).
#[must_use]
pub fn workspace_outline(g: &Geometry) -> Vec<(f64, f64)> {
    let [x0, x1] = g.x_range();
    let n = 200;
    let xs: Vec<f64> = (0..=n)
        .map(|k| x0 + (x1 - x0) * f64::from(k) / f64::from(n))
        .collect();
    let mut lower = Vec::new();
    let mut upper = Vec::new();
    for x in xs {
        if let Some([lo, hi]) = g.y_bounds_at(x) {
            lower.push((x, lo));
            upper.push((x, hi));
        }
    }
    upper.reverse();
    lower.into_iter().chain(upper).collect()
}

/// The workspace with its limits, the measured poses and the paths (the paper's Fig. 3).
#[must_use]
pub fn workspace_figure(g: &Geometry, measured: &[Pose<2>], paths: &[(String, Vec<Pose<2>>)]) -> Figure {
    let mut f = Figure::new("Workspace, measured poses and paths", "x (mm)", "y (mm)");
    f.series.push(Series {
        name: "workspace limit".into(),
        points: workspace_outline(g),
        style: SeriesStyle::Outline,
        color: GREY,
    });
    if !measured.is_empty() {
        f.series.push(Series {
            name: format!("measured poses ({})", measured.len()),
            points: measured.iter().map(|p| (p.x, p.y)).collect(),
            style: SeriesStyle::Points,
            color: BLUE,
        });
    }
    let colours = [RED, GREEN, (160, 80, 200), (220, 130, 20)];
    for (k, (name, pts)) in paths.iter().enumerate() {
        f.series.push(Series {
            name: format!("path {name}"),
            points: pts.iter().map(|p| (p.x, p.y)).collect(),
            style: SeriesStyle::Line,
            color: colours[k % colours.len()],
        });
    }
    f.fit()
}

/// The error of a path's component before and after calibration along the path (the
/// paper's Figs. 5 and 6), on a log axis, with the instrument's noise as a dashed line.
#[must_use]
pub fn path_error_figure(path: &PathResult, noise_um: f64) -> Figure {
    let (component, along): (fn(&Pose<2>) -> f64, &str) = match path.axis {
        Axis::X => (|e| e.x, "x"),
        Axis::Y => (|e| e.y, "y"),
    };
    let first = path.targets.first().copied().unwrap_or_default();
    let last = path.targets.last().copied().unwrap_or_default();
    let (position, axis_label): (fn(&Pose<2>) -> f64, &str) =
        if (last.x - first.x).abs() >= (last.y - first.y).abs() {
            (|p| p.x, "x (mm)")
        } else {
            (|p| p.y, "y (mm)")
        };
    let mut f = Figure::new(
        format!("Path {}: |{along} error| before and after calibration", path.name),
        format!("target {axis_label}"),
        format!("|{along}_actual − {along}_target| (µm, log)"),
    );
    f.log_y = true;
    let series = |errors: &[Pose<2>]| -> Vec<(f64, f64)> {
        path.targets
            .iter()
            .zip(errors)
            .map(|(t, e)| (position(t), component(e).abs() * 1e3))
            .collect()
    };
    f.series.push(Series {
        name: "before".into(),
        points: series(&path.before),
        style: SeriesStyle::Line,
        color: RED,
    });
    f.series.push(Series {
        name: "after".into(),
        points: series(&path.after),
        style: SeriesStyle::Line,
        color: BLUE,
    });
    if noise_um > 0.0 {
        let xs: Vec<f64> = path.targets.iter().map(position).collect();
        let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(*x), b.max(*x))
        });
        f.series.push(Series {
            name: format!("instrument σ = {noise_um} µm"),
            points: vec![(lo, noise_um), (hi, noise_um)],
            style: SeriesStyle::Dashed,
            color: GREY,
        });
    }
    f.fit()
}

/// A heat map of |error| (µm) over an n × n grid of the geometry's bounding box, with the
/// error vectors as arrows; `error` gives the error vector (mm) at a target, `None` where
/// there is none (outside the workspace or the map).
pub fn error_map_figure(
    title: &str,
    g: &Geometry,
    n: usize,
    mut error: impl FnMut(&Pose<2>) -> Option<Pose<2>>,
) -> Figure {
    let [x0, x1] = g.x_range();
    let [y0, y1] = g.y_range();
    let xs: Vec<f64> = (0..n)
        .map(|k| x0 + (x1 - x0) * (k as f64 + 0.5) / n as f64)
        .collect();
    let ys: Vec<f64> = (0..n)
        .map(|k| y0 + (y1 - y0) * (k as f64 + 0.5) / n as f64)
        .collect();
    let mut values = Vec::with_capacity(n * n);
    let mut vectors = Vec::new();
    for y in &ys {
        for x in &xs {
            let p = Pose::<2>::new(*x, *y);
            let e = if g.check_pose(p.x, p.y).is_ok() {
                error(&p)
            } else {
                None
            };
            values.push(e.map(|e| e.norm() * 1e3));
            if let Some(e) = e {
                vectors.push(((p.x, p.y), (e.x, e.y)));
            }
        }
    }
    let mut f = Figure::new(title, "x (mm)", "y (mm)");
    f.heat = Some(Heat {
        xs: xs.clone(),
        ys,
        values,
        label: "|error| (µm)".into(),
        points: Vec::new(),
        floor: 0.0,
    });
    arrows(&mut f, &vectors, (x1 - x0) / n as f64);
    f.series.push(Series {
        name: String::new(),
        points: workspace_outline(g),
        style: SeriesStyle::Outline,
        color: GREY,
    });
    f.fit()
}

/// Arrows scaled so that the longest is 0.9 of a cell, every second one for legibility.
fn arrows(f: &mut Figure, vectors: &[Arrow], cell: f64) {
    let longest = vectors
        .iter()
        .map(|(_, (dx, dy))| dx.hypot(*dy))
        .fold(0.0, f64::max);
    if longest > 0.0 {
        let scale = 0.9 * cell / longest;
        f.arrows = vectors
            .iter()
            .step_by(2)
            .map(|(p, (dx, dy))| (*p, (dx * scale, dy * scale)))
            .collect();
        f.arrow_note = Some(format!(
            "arrows: the longest, {:.4} µm, is drawn {:.1} mm long",
            longest * 1e3,
            0.9 * cell
        ));
    }
}

/// |error| (µm) at scattered poses as coloured discs, with the workspace limit.
#[must_use]
pub fn scattered_error_figure(title: &str, g: &Geometry, errors: &[(Pose<2>, Pose<2>)]) -> Figure {
    let mut f = Figure::new(title, "x (mm)", "y (mm)");
    f.heat = Some(Heat {
        xs: Vec::new(),
        ys: Vec::new(),
        values: Vec::new(),
        label: "|error| (µm)".into(),
        points: errors.iter().map(|(p, e)| ((p.x, p.y), e.norm() * 1e3)).collect(),
        floor: 0.0,
    });
    f.series.push(Series {
        name: String::new(),
        points: workspace_outline(g),
        style: SeriesStyle::Outline,
        color: GREY,
    });
    f.fit()
}

/// The singular values of the column-scaled identification Jacobian, on a log axis, with
/// the rank tolerance.
#[must_use]
pub fn singular_values_figure(a: &Analysis) -> Figure {
    let mut f = Figure::new(
        "Identifiability: singular values of the scaled Jacobian",
        "index",
        "singular value (log)",
    );
    f.log_y = true;
    let floor = a.singular_values.first().copied().unwrap_or(1.0) * 1e-17;
    f.series.push(Series {
        name: format!("rank {} of {}", a.rank, a.names.len()),
        points: a
            .singular_values
            .iter()
            .enumerate()
            .map(|(k, s)| ((k + 1) as f64, s.max(floor)))
            .collect(),
        style: SeriesStyle::Points,
        color: BLUE,
    });
    let smax = a.singular_values.first().copied().unwrap_or(1.0);
    let n = a.singular_values.len() as f64;
    f.series.push(Series {
        name: "rank tolerance".into(),
        points: vec![
            (1.0, smax * pkcal_calib::identify::RANK_TOLERANCE),
            (n, smax * pkcal_calib::identify::RANK_TOLERANCE),
        ],
        style: SeriesStyle::Dashed,
        color: GREY,
    });
    f.fit()
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_sim::{Scenario, simulate};

    #[test]
    fn path_figures_hold_both_series_with_every_point() {
        let r = simulate(&Scenario::paper_2015(), 1).expect("runs");
        for path in &r.paths {
            let f = path_error_figure(path, 0.0);
            assert_eq!(f.series.len(), 2);
            assert!(f.series.iter().all(|s| s.points.len() == 41));
            assert!(f.log_y);
            for s in &f.series {
                for (x, y) in &s.points {
                    assert!(*x >= f.x_range.0 && *x <= f.x_range.1);
                    assert!(
                        *y > 0.0 && *y >= f.y_range.0 && *y <= f.y_range.1,
                        "{y} in {:?}",
                        f.y_range
                    );
                }
            }
        }
        let noisy = path_error_figure(&r.paths[0], 5.0);
        assert_eq!(noisy.series.len(), 3);
        assert_eq!(noisy.series[2].points, vec![(150.0, 5.0), (550.0, 5.0)]);
    }

    #[test]
    fn workspace_outline_follows_the_limits() {
        let g = Geometry::paper_2015();
        let outline = workspace_outline(&g);
        for (x, y) in &outline {
            assert!(
                g.check_pose(*x, *y).is_ok() || g.check_pose(*x - 1e-9, *y).is_ok(),
                "({x}, {y})"
            );
        }
        let f = workspace_figure(
            &g,
            &[Pose::<2>::new(300.0, 300.0)],
            &[(
                "x".into(),
                vec![Pose::<2>::new(150.0, 300.0), Pose::<2>::new(550.0, 300.0)],
            )],
        );
        assert_eq!(f.series.len(), 3);
        assert!(f.x_range.0 < g.x_range()[0] && f.x_range.1 > g.x_range()[1]);
    }

    #[test]
    fn error_maps_cover_only_the_workspace() {
        let g = Geometry::paper_2015();
        let f = error_map_figure("t", &g, 20, |_| Some(Pose::<2>::new(0.001, 0.002)));
        let heat = f.heat.as_ref().expect("heat");
        assert_eq!(heat.values.len(), 400);
        let inside = heat.values.iter().flatten().count();
        assert!(inside > 100 && inside < 400, "{inside}");
        assert!((heat.range().1 - 5f64.sqrt()).abs() < 1e-9);
        assert!(!f.arrows.is_empty());
    }
}

//! Slice figures against independent computations: error fields of machines whose errors
//! have a closed-form effect, re-derived here without the library's kinematics.

use pkcal_core::nalgebra::{Matrix3, Vector3};
use pkcal_core::{Kind, LinearDelta, Pose, Stewart};
use pkcal_report::render::{to_png, to_svg};
use pkcal_report::sampling::{grid_slice, outline};
use pkcal_report::slices::{
    longest_xy, nice_below, orientation_error_figure, xy_error_figure, z_error_figure,
};

/// `machine` with the named errors set.
fn with<K: Kind<N, M>, const N: usize, const M: usize>(machine: &K, errors: &[(&str, f64)]) -> K {
    let mut p = machine.params();
    for (name, v) in errors {
        p[K::INFO.param_index(name).expect("a parameter")] = *v;
    }
    machine.try_with_params(&p).expect("valid")
}

/// The error field of `real` driven by `nominal`'s ideal inverse kinematics.
fn driven<K: Kind<N, M>, const N: usize, const M: usize>(
    nominal: &K,
    real: &K,
) -> impl FnMut(&Pose<M>) -> Option<Pose<M>> {
    move |p| {
        let q = nominal.ideal_inverse(p).ok()?;
        Some(real.pose_error(&real.forward(&q).ok()?, p))
    }
}

/// Klipper's carriage height over (x, y, z) for a tower at (tx, ty), arm L.
fn carriage(t: (f64, f64), l: f64, p: &Vector3<f64>) -> f64 {
    p.z + (l * l - (p.x - t.0).powi(2) - (p.y - t.1).powi(2)).sqrt()
}

/// The effector where three arm spheres (centres `c`, radius `l`) meet, near `start`: Newton
/// on |p − cᵢ|² − l² = 0.
fn trilaterate(c: &[Vector3<f64>; 3], l: f64, start: Vector3<f64>) -> Vector3<f64> {
    let mut p = start;
    for _ in 0..50 {
        let f = Vector3::from_fn(|i, _| (p - c[i]).norm_squared() - l * l);
        let j = Matrix3::from_fn(|i, k| 2.0 * (p - c[i])[k]);
        p -= j.lu().solve(&f).expect("regular");
    }
    p
}

#[test]
fn a_common_endstop_error_lifts_the_whole_bed_by_itself() {
    let nominal = LinearDelta::kossel_plus_2017();
    let real = with(
        &nominal,
        &[("endstop_a", 0.3), ("endstop_b", 0.3), ("endstop_c", 0.3)],
    );
    let slice = grid_slice(&nominal, 0.0, 25, driven(&nominal, &real));
    let f = z_error_figure("bed", &slice);
    let heat = f.heat.expect("heat");
    let present: Vec<f64> = heat.values.iter().flatten().copied().collect();
    // The print disc of radius 115 mm covers π/4 of its square: 491 of 625 cells ± the rim.
    assert!((440..=530).contains(&present.len()), "{} cells", present.len());
    for v in present {
        assert!((v - 300.0).abs() < 1e-6, "{v} µm");
    }
}

#[test]
fn one_endstop_error_tilts_the_bed_as_the_arm_spheres_say() {
    let nominal = LinearDelta::kossel_plus_2017();
    let delta = 0.5;
    let real = with(&nominal, &[("endstop_a", delta)]);
    let slice = grid_slice(&nominal, 0.0, 21, driven(&nominal, &real));
    let (r, l) = (134.4, 269.0);
    let towers = [210.0f64, 330.0, 90.0].map(|d| (r * d.to_radians().cos(), r * d.to_radians().sin()));
    let mut checked = 0;
    let mut extremes = (f64::INFINITY, f64::NEG_INFINITY);
    for ((x, y), e) in slice.positions().into_iter().zip(&slice.errors) {
        let inside = x.hypot(y) <= 115.0;
        assert_eq!(e.is_some(), inside, "({x}, {y})");
        let Some(e) = e else { continue };
        let target = Vector3::new(x, y, 0.0);
        // Carriage a sits δ higher than the nominal model puts it; b and c where it does.
        let centres: [Vector3<f64>; 3] = core::array::from_fn(|i| {
            let lift = if i == 0 { delta } else { 0.0 };
            Vector3::new(towers[i].0, towers[i].1, carriage(towers[i], l, &target) + lift)
        });
        let reached = trilaterate(&centres, l, target);
        for k in 0..3 {
            assert!(
                (e[k] - (reached - target)[k]).abs() < 1e-9,
                "({x}, {y}) axis {k}: {e:?} against {reached}"
            );
        }
        extremes = (extremes.0.min(e[2]), extremes.1.max(e[2]));
        checked += 1;
    }
    assert!(checked > 250, "{checked}");
    // Near tower a the bed rises almost by δ; across from it, it tips below the nominal.
    assert!(extremes.1 > 0.8 * delta && extremes.0 < 0.0, "{extremes:?}");
    let f = xy_error_figure("xy", &slice);
    assert_eq!(f.arrows.len(), checked);
}

#[test]
fn the_outline_of_the_bed_is_the_print_circle() {
    let nominal = LinearDelta::kossel_plus_2017();
    let o = outline(&nominal, 0.0);
    assert_eq!(o.len(), 120);
    for (x, y) in o {
        assert!((x.hypot(y) - 115.0).abs() < 0.3, "({x}, {y})");
    }
}

#[test]
fn a_turned_hexapod_base_is_one_orientation_error_everywhere() {
    let nominal = Stewart::real_sized();
    let phi = 0.2f64.to_radians();
    let (s, c) = phi.sin_cos();
    let mut errors = Vec::new();
    for (i, b) in nominal.geometry().base_joints().iter().enumerate() {
        // Every base joint turned by φ about the base's z axis: the whole machine turns.
        let turned = (c * b[0] - s * b[1], s * b[0] + c * b[1]);
        errors.push((format!("base_{}_x", i + 1), turned.0 - b[0]));
        errors.push((format!("base_{}_y", i + 1), turned.1 - b[1]));
    }
    let named: Vec<(&str, f64)> = errors.iter().map(|(n, v)| (n.as_str(), *v)).collect();
    let real = with(&nominal, &named);
    let home = nominal.geometry().home();
    let slice = grid_slice(&nominal, home[2], 11, driven(&nominal, &real));
    let f = orientation_error_figure("o", &slice);
    let heat = f.heat.expect("heat");
    let present: Vec<f64> = heat.values.iter().flatten().copied().collect();
    assert!(present.len() > 20, "{} cells", present.len());
    for v in &present {
        assert!((v - 0.2).abs() < 1e-9, "{v}°");
    }
    // Each point moves as the turn carries it: (Rz(φ) − I)(x, y), z unchanged.
    for ((x, y), e) in slice.positions().into_iter().zip(&slice.errors) {
        let Some(e) = e else { continue };
        let want = (c * x - s * y - x, s * x + c * y - y);
        assert!(
            (e[0] - want.0).abs() < 1e-9 && (e[1] - want.1).abs() < 1e-9,
            "{e:?}"
        );
        assert!(e[2].abs() < 1e-9);
    }
}

/// Whether every tag of an XML document is closed in order (comments and declarations
/// skipped, `void` elements never closed).
fn balanced(text: &str, void: &[&str]) -> Result<usize, String> {
    let mut stack: Vec<String> = Vec::new();
    let mut count = 0;
    let mut rest = text;
    while let Some(open) = rest.find('<') {
        rest = &rest[open + 1..];
        let close = rest.find('>').ok_or("a tag is not closed")?;
        let tag = &rest[..close];
        rest = &rest[close + 1..];
        if tag.starts_with('!') || tag.starts_with('?') {
            continue;
        }
        let name: String = tag
            .trim_start_matches('/')
            .chars()
            .take_while(|c| c.is_alphanumeric() || *c == '-')
            .collect();
        if let Some(stripped) = tag.strip_prefix('/') {
            let top = stack.pop().ok_or(format!("</{stripped}> closes nothing"))?;
            if top != name {
                return Err(format!("<{top}> closed by </{name}>"));
            }
        } else if !tag.ends_with('/') && !void.contains(&name.as_str()) {
            stack.push(name);
        }
        count += 1;
    }
    if stack.is_empty() {
        Ok(count)
    } else {
        Err(format!("unclosed: {stack:?}"))
    }
}

#[test]
fn slice_figures_render_to_well_formed_svg_and_png_of_their_size() {
    let nominal = LinearDelta::kossel_plus_2017();
    let real = with(&nominal, &[("endstop_a", 0.5), ("radius_b", 0.3)]);
    let slice = grid_slice(&nominal, 0.0, 21, driven(&nominal, &real));
    let heat = z_error_figure("Bed error", &slice);
    let quiver = xy_error_figure("XY error at z = 0 mm", &slice);
    for f in [&heat, &quiver] {
        let svg = to_svg(f, (900, 560)).expect("renders");
        let tags = balanced(&svg, &[]).expect("well formed");
        assert!(tags > 100, "{tags}");
        assert!(svg.contains(&f.title));
        assert!(svg.contains("x (mm)") && svg.contains("y (mm)"));
    }
    let svg = to_svg(&heat, (900, 560)).expect("renders");
    assert!(svg.contains("z error (µm)"), "the colour bar's label");
    let svg = to_svg(&quiver, (900, 560)).expect("renders");
    let key = nice_below(longest_xy(&slice) * 1e3);
    assert!(key >= 100.0, "{key} µm");
    assert!(svg.contains(&format!("key: {key} µm of error")), "the quiver key");
    let dir = tempfile_dir();
    let png = dir.join("bed.png");
    to_png(&heat, (640, 400), &png).expect("writes");
    let bytes = std::fs::read(&png).expect("read");
    assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n");
    let be = |k: usize| u32::from_be_bytes([bytes[k], bytes[k + 1], bytes[k + 2], bytes[k + 3]]);
    assert_eq!((be(16), be(20)), (640, 400));
    let _ = std::fs::remove_dir_all(dir);
}

fn tempfile_dir() -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("pkcal-report-slices-{}", std::process::id()));
    std::fs::create_dir_all(&d).expect("dir");
    d
}

#[test]
fn the_balance_check_finds_a_broken_document() {
    assert!(balanced("<svg><g></svg>", &[]).is_err());
    assert!(balanced("<svg><g/><rect></rect></svg>", &[]).is_ok());
}

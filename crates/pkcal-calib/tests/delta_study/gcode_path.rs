//! Issue 13's "G-code pre-compensation with that model": printers of the study calibrated
//! from their data, a slicer-style program rewritten through the fitted model
//! (`pkcal_firmware::precompensate`, as `pkcal gcode --machine FITTED.toml` does), then run
//! on the true printer by a firmware with the nominal geometry, which moves straight
//! between the points it is told (Klipper's straight Cartesian moves, its own inverse
//! kinematics). Measured: the distance of the true effector, sampled along every told
//! piece, from its intended point on the path (along the path as well as across it), after
//! the rotation about z and the shift in x and y that no print shows
//! ([`super::without_gauge`]).

use pkcal_calib::ident::identify;
use pkcal_core::testing::SplitMix;
use pkcal_core::{Kind, LinearDelta, Mechanism, Pose};

use super::{draw, median, object_data, pkcal_options, without_gauge, xyz_grid};

/// Printers per data set (the study's first ones).
const GCODE_PRINTERS: u64 = 8;

/// The program's targets: hexagons of radius 30, 60 and 90 mm and a diagonal, at z =
/// 0.3, 50, 100 and 150 mm.
fn targets() -> Vec<[f64; 3]> {
    let mut out = Vec::new();
    for z in [0.3, 50.0, 100.0, 150.0] {
        for r in [30.0, 60.0, 90.0] {
            for k in 0..=6 {
                let a = (60.0 * f64::from(k) + 15.0).to_radians();
                out.push([r * a.cos(), r * a.sin(), z]);
            }
        }
        out.extend([[-70.0, -70.0, z], [70.0, 70.0, z]]);
    }
    out
}

fn program(targets: &[[f64; 3]]) -> String {
    let mut text = String::from("G21\nG90\nM83\n");
    for t in targets {
        text.push_str(&format!("G1 X{:.3} Y{:.3} Z{:.3} E0.5 F3000\n", t[0], t[1], t[2]));
    }
    text
}

/// The X, Y and Z told by each G0/G1 line of `text` (modal: an axis not given keeps its
/// value).
fn told_points(text: &str) -> Vec<[f64; 3]> {
    let mut at = [f64::NAN; 3];
    let mut out = Vec::new();
    for line in text
        .lines()
        .filter(|l| l.starts_with("G1 ") || l.starts_with("G0 "))
    {
        for word in line.split_whitespace() {
            if let Some(k) = "XYZ".find(&word[..1]) {
                at[k] = word[1..].parse().expect("a number");
            }
        }
        out.push(at);
    }
    out
}

/// The nearest point to `p` on the polyline through `path`.
fn foot(path: &[[f64; 3]], p: &Pose<3>) -> Pose<3> {
    let mut best = (f64::INFINITY, Pose::<3>::zeros());
    for w in path.windows(2) {
        let (a, b) = (Pose::<3>::from(w[0]), Pose::<3>::from(w[1]));
        let ab = b - a;
        let s = if ab.norm_squared() > 0.0 {
            ((p - a).dot(&ab) / ab.norm_squared()).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let q = a + ab * s;
        if (p - q).norm() < best.0 {
            best = ((p - q).norm(), q);
        }
    }
    best.1
}

/// The rms distance, µm, of `truth`'s effector from the program's path when the program is
/// pre-compensated through `model` and run by the nominal firmware.
fn path_rms_um(model: &LinearDelta, truth: &LinearDelta, tolerance_mm: f64) -> f64 {
    let firmware = truth.to_nominal();
    let path = targets();
    let options = pkcal_firmware::Options {
        tolerance: tolerance_mm,
        ..pkcal_firmware::Options::default()
    };
    let rewrite = pkcal_firmware::precompensate(&program(&path), &options, |p: [f64; 3]| {
        let q = model.inverse(&Pose::<3>::from(p))?;
        firmware.ideal_forward(&q).map(<[f64; 3]>::from)
    })
    .expect("rewrites");
    let told = told_points(&rewrite.text);
    // Each sample's intended point: where the model puts the effector at the sample's
    // command, moved onto the path (the rewrite keeps it within its tolerance); so errors
    // along the path count as well as across it.
    let (mut intended, mut reached) = (Vec::new(), Vec::new());
    for w in told.windows(2) {
        for k in 1..=4 {
            let s = f64::from(k) / 4.0;
            let t = Pose::<3>::from(w[0]) * (1.0 - s) + Pose::<3>::from(w[1]) * s;
            let q = firmware
                .ideal_inverse(&t)
                .expect("the firmware reaches its point");
            intended.push(foot(&path, &model.forward(&q).expect("the model places it")));
            reached.push(truth.forward(&q).expect("the printer reaches it"));
        }
    }
    let aligned = without_gauge(&intended, &reached);
    let sum: f64 = aligned
        .iter()
        .zip(&intended)
        .map(|(r, i)| (r - i).norm_squared())
        .sum();
    (sum / aligned.len() as f64).sqrt() * 1e3
}

/// Medians over [`GCODE_PRINTERS`] of the path rms, µm: through the model fitted to
/// `make`'s data, through the true printer itself (what the rewrite alone leaves), and
/// unrewritten (the nominal model: what the firmware does without pkcal).
fn study_path(
    make: impl Fn(&LinearDelta, &mut SplitMix) -> Vec<pkcal_calib::ident::Observation<3, 3>>,
) -> [f64; 3] {
    let nominal = LinearDelta::default_machine();
    let mut rms = [Vec::new(), Vec::new(), Vec::new()];
    for seed in 0..GCODE_PRINTERS {
        let mut rng = SplitMix::new(7000 + seed);
        let truth = draw(&mut rng);
        let data = make(&truth, &mut rng);
        let fit = identify(&nominal, &data, &pkcal_options(&nominal, &data)).expect("pkcal's fit");
        rms[0].push(path_rms_um(&fit.machine, &truth, 1e-3));
        rms[1].push(path_rms_um(&truth, &truth, 1e-3));
        rms[2].push(path_rms_um(&truth.to_nominal(), &truth, 1e-3));
    }
    rms.map(median)
}

/// The issue's "G-code pre-compensation with that model: the simulated printer, driven by
/// the nominal kinematics on the rewritten file, follows the intended path within 10 µm
/// rms". Measured (median of 8 printers): unrewritten 927 µm; rewritten through the true
/// model 0.27 µm (the rewrite alone, tolerance 1 µm); through the model fitted to the
/// 5×5×3 XYZ grid 3.5 µm; through the model fitted to the printable object 25.7 µm, that
/// model's own error (the study's 30.7 µm XYZ rms over the volume, within its ≤ 36 µm): the
/// rewrite adds a fraction of a micrometre to any model's error.
#[test]
fn gcode_rewritten_through_the_fitted_model_follows_the_path() {
    let [xyz, exact, nominal] = study_path(xyz_grid);
    let [object, ..] = study_path(object_data);
    eprintln!(
        "G-code path rms (µm, median of {GCODE_PRINTERS}): unrewritten {nominal:.1}, \
         rewritten through the true model {exact:.2}, through the XYZ 5x5x3 fit {xyz:.1}, \
         through the object fit {object:.1}"
    );
    assert!(nominal > 300.0, "unrewritten {nominal:.1} µm");
    assert!(exact <= 1.0, "the rewrite alone {exact:.2} µm");
    assert!(xyz <= 10.0, "XYZ 5x5x3 fit: path rms {xyz:.1} µm");
    assert!(object <= 36.0, "object fit: path rms {object:.1} µm");
}

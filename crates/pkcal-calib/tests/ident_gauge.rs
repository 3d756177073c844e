//! The identifiability report finds the gauge freedoms that a derivation predicts.
//!
//! * Stewart platform, full poses in the base frame: the 42 geometric parameters have no
//!   gauge freedom (`pkcal_core::stewart::gauge`'s analysis); with the instrument's and the
//!   target's frames added (60 parameters), exactly 12, spanning `gauge_basis`. At a
//!   single orientation, 18 (δBᵢ = R·δPᵢ is invisible).
//! * Linear delta from z probes at z = 0 alone: the rank is short by at least a rotation
//!   about z, a shift in x and y and a common scale, which are exact symmetries of the
//!   model (derived in the test below).

mod ident_support;

use ident_support::{full_poses, partial_poses};
use nalgebra::{DMatrix, DVector};
use pkcal_calib::ident::{IdentOptions, Observation, analyse, assess};
use pkcal_core::stewart::gauge::{EXTENDED_PARAMS, gauge_basis, measured_pose_jacobian};
use pkcal_core::testing::{SplitMix, admissible_poses, random_machine};
use pkcal_core::{Kind, LinearDelta, Mechanism, Pose, Stewart};

const SIGMA: [f64; 6] = [0.01, 0.01, 0.01, 0.002, 0.002, 0.002];

fn geometric() -> IdentOptions {
    IdentOptions {
        fix: (1..=6).map(|i| format!("scale_{i}")).collect(),
        ..IdentOptions::default()
    }
}

/// The distance of `g` from the span of the columns of `basis` (orthonormal), relative.
fn off_span(basis: &DMatrix<f64>, g: &DVector<f64>) -> f64 {
    let projected = basis * (basis.transpose() * g);
    (g - projected).norm() / g.norm()
}

fn unseen_basis(directions: &[DVector<f64>]) -> DMatrix<f64> {
    DMatrix::from_columns(directions)
}

#[test]
fn stewart_full_poses_in_the_base_frame_see_all_42_geometric_parameters() {
    let mut rng = SplitMix::new(5);
    let truth: Stewart = random_machine(&mut rng, 1.0);
    let poses = admissible_poses(&Stewart::default_machine(), &mut rng, 60);
    let obs = full_poses(&truth, &poses, &Pose::<6>::from(SIGMA), &mut rng);
    let report = assess(&truth, &obs, &geometric()).expect("report");
    assert_eq!(report.rank, 42, "singular values {:?}", report.singular_values);
    assert!(report.unseen.is_empty());
    assert!(report.standard_errors.iter().all(Option::is_some));
}

#[test]
fn stewart_with_instrument_and_target_frames_has_the_12_gauge_freedoms_of_gauge_basis() {
    let mut rng = SplitMix::new(6);
    let truth: Stewart = random_machine(&mut rng, 1.0);
    let poses = admissible_poses(&Stewart::default_machine(), &mut rng, 60);
    let mut typical: Vec<f64> = Stewart::INFO.params.iter().map(|p| p.typical).collect();
    typical.extend([1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3, 1.0, 1.0, 1.0, 1e-3, 1e-3, 1e-3]);
    let mut j = DMatrix::zeros(6 * poses.len(), EXTENDED_PARAMS);
    for (i, pose) in poses.iter().enumerate() {
        let q = truth.inverse(pose).expect("real IK");
        let reached = truth.forward(&q).expect("FK");
        let block = measured_pose_jacobian(&truth, &reached).expect("jacobian");
        for r in 0..6 {
            for c in 0..EXTENDED_PARAMS {
                j[(6 * i + r, c)] = block[(r, c)] / SIGMA[r] * typical[c];
            }
        }
    }
    let names: Vec<String> = (0..EXTENDED_PARAMS).map(|c| format!("p{c}")).collect();
    let report = analyse(&j, &names, &typical, None, 1e-8);
    assert_eq!(
        report.unseen.len(),
        12,
        "singular values {:?}",
        report.singular_values
    );
    let basis = unseen_basis(
        &report
            .unseen
            .iter()
            .map(|c| c.direction.clone())
            .collect::<Vec<_>>(),
    );
    for g in gauge_basis(&truth) {
        let scaled = DVector::from_fn(EXTENDED_PARAMS, |c, _| g.direction[c] / typical[c]);
        let off = off_span(&basis, &scaled);
        assert!(off < 1e-6, "{} is {off:e} off the unseen span", g.name);
    }
    assert_eq!(report.standard_errors.iter().filter(|s| s.is_none()).count(), 12);
}

#[test]
fn stewart_at_a_single_orientation_leaves_18_combinations_unseen() {
    let mut rng = SplitMix::new(7);
    let truth: Stewart = random_machine(&mut rng, 1.0);
    let mut poses = admissible_poses(&Stewart::default_machine(), &mut rng, 400);
    let home = Stewart::default_machine().geometry().home();
    for p in &mut poses {
        for k in 3..6 {
            p[k] = home[k];
        }
    }
    poses.retain(|p| Stewart::default_machine().check_pose(p).is_ok());
    poses.truncate(60);
    // The truth is driven to the targets themselves (real IK), so that every measured
    // pose has exactly one orientation; at the nominal commands the real machine's
    // orientation varies slightly and the 18 are only weakly seen (singular values
    // 4e-5..6e-3 against 0.24 and more, measured with seed 7).
    let obs: Vec<_> = poses
        .iter()
        .map(|p| {
            let command = truth.inverse(p).expect("real IK");
            Observation::full_pose(command, *p, 0.01)
        })
        .collect();
    let report = assess(&truth, &obs, &geometric()).expect("report");
    assert_eq!(
        report.unseen.len(),
        18,
        "{} poses; singular values {:?}",
        poses.len(),
        report.singular_values
    );
}

/// The parameter change (21, in parameter units) of each exact symmetry of the delta model
/// about z: a rotation by 1° about z, a shift of 1 mm in x and in y, a common scale of 1e-3.
fn delta_symmetries(delta: &LinearDelta) -> Vec<DVector<f64>> {
    let g = delta.geometry();
    let r = g.delta_radius();
    let angles = g.spec().tower_angle_deg;
    let (arms, abs_endstop) = (g.arm_length(), g.abs_endstop());
    let mut rotation = DVector::zeros(21);
    let mut shift_x = DVector::zeros(21);
    let mut shift_y = DVector::zeros(21);
    let mut scale = DVector::zeros(21);
    for i in 0..3 {
        let (s, c) = angles[i].to_radians().sin_cos();
        rotation[3 + i] = 1.0;
        // A shift d moves tower i radially by d·r̂ and tangentially by d·t̂ (angle d·t̂/R).
        shift_x[i] = c;
        shift_x[3 + i] = (-s / r).to_degrees();
        shift_y[i] = s;
        shift_y[3 + i] = (c / r).to_degrees();
        scale[i] = 1e-3 * r;
        scale[6 + i] = 1e-3 * arms[i];
        scale[9 + i] = 1e-3 * abs_endstop[i];
        scale[18 + i] = 1e-3;
    }
    vec![rotation, shift_x, shift_y, scale]
}

fn bed_grid(n: usize, radius: f64) -> Vec<Pose<3>> {
    let mut out = Vec::new();
    for i in 0..n {
        for k in 0..n {
            let x = -radius + 2.0 * radius * i as f64 / (n - 1) as f64;
            let y = -radius + 2.0 * radius * k as f64 / (n - 1) as f64;
            if x.hypot(y) <= radius + 1e-9 {
                out.push(Pose::<3>::new(x, y, 0.0));
            }
        }
    }
    out
}

#[test]
fn delta_z_probes_alone_miss_rotation_shift_and_scale_and_say_what_to_measure() {
    let delta = LinearDelta::default_machine();
    let mut rng = SplitMix::new(8);
    let mask = [false, false, true];
    let obs = partial_poses(
        &delta,
        &bed_grid(7, 100.0),
        &mask,
        &Pose::<3>::repeat(0.01),
        &mut rng,
    );
    let report = assess(&delta, &obs, &IdentOptions::default()).expect("report");
    assert!(report.unseen.len() >= 4, "unseen {}", report.unseen.len());
    let basis = unseen_basis(
        &report
            .unseen
            .iter()
            .map(|c| c.direction.clone())
            .collect::<Vec<_>>(),
    );
    let typical: Vec<f64> = LinearDelta::INFO.params.iter().map(|p| p.typical).collect();
    for (name, g) in ["rotation about z", "shift x", "shift y", "common scale"]
        .iter()
        .zip(delta_symmetries(&delta))
    {
        let scaled = DVector::from_fn(21, |c, _| g[c] / typical[c]);
        let off = off_span(&basis, &scaled);
        assert!(off < 1e-6, "{name} is {off:e} off the unseen span");
    }
    let advice = report.advice.join("\n");
    for phrase in [
        "add distance measurements",
        "probe at a second height",
        "measure XY at",
    ] {
        assert!(advice.contains(phrase), "advice lacks `{phrase}`:\n{advice}");
    }
    assert_eq!(
        report.standard_errors.iter().filter(|s| s.is_none()).count(),
        report.unseen.len()
    );
    eprintln!("z probes on a 7x7 grid: rank {} of 21; unseen:", report.rank);
    for c in &report.unseen {
        eprintln!(
            "  {} (hides {:.1} µm per typical)",
            c.text,
            c.hidden_position_um.unwrap_or(f64::NAN)
        );
    }
    eprintln!("weak (singular value < 1):");
    for c in &report.weak {
        let hidden = c.hidden_position_um.unwrap_or(f64::NAN);
        eprintln!(
            "  s = {:.3}: {} (hides {hidden:.1} µm per typical)",
            c.singular_value, c.text
        );
    }
    eprintln!("advice:\n{advice}");
    // Data at z = 0 only: the rail tilts are seen worse than their typical error.
    let tilt = |c: &pkcal_calib::ident::Combination| {
        c.terms
            .iter()
            .any(|(n, v)| n.starts_with("tilt_") && v.abs() >= 0.2)
    };
    assert!(report.weak.iter().any(tilt), "no weak combination with a tilt");
}

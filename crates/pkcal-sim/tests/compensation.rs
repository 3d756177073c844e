//! Compensation converges wherever a solution exists (issue 11): on machines far from the
//! built-in one, every target whose solution lies inside the measured map is compensated,
//! and the real machine then lands on the target.

use pkcal_calib::maps::{Method, Sample, Smoothing, fit_map};
use pkcal_core::compensation::{CompensationError, Outside, compensate};
use pkcal_core::{ErrorField, ErrorParams, Geometry, Mechanism, Pose, Scissor};
use pkcal_sim::paths::{grid, random_targets};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const REGION_X: [f64; 2] = [150.0, 550.0];
const REGION_Y: [f64; 2] = [200.0, 400.0];

/// Noise-free measurements of `real` on the README's 21×21 grid.
fn measure(real: &Scissor) -> Vec<Sample> {
    grid(REGION_X, REGION_Y, 21, 21)
        .iter()
        .map(|p| {
            let command = real.ideal_inverse(p).expect("inside the formula's domain");
            Sample {
                command,
                measured: real.forward(&command).expect("assembles"),
            }
        })
        .collect()
}

/// What compensating held-out targets with a map of `real` gives: the number of targets
/// that failed although their solution lies inside the map, the failures' messages, and
/// the errors (µm) of the real machine at the compensated targets.
struct HeldOut {
    failures: Vec<String>,
    errors_um: Vec<f64>,
}

fn held_out(real: &Scissor, targets: &[Pose<2>]) -> HeldOut {
    let model = real.to_nominal();
    let (field, _) = fit_map(&model, &measure(real), Method::Bicubic, Smoothing::Auto).expect("fits");
    let mut out = HeldOut {
        failures: Vec::new(),
        errors_um: Vec::new(),
    };
    for p in targets {
        match compensate(&model, &field, p, Outside::Refuse) {
            Ok(q) => out
                .errors_um
                .push((real.forward(&q).expect("assembles") - p).norm() * 1e3),
            // Outside is honest only when the map's own extension, solved to the end, puts
            // the solution outside the region: checked independently by extrapolating.
            Err(CompensationError::OutsideRegion { .. }) => {
                let q = compensate(&model, &field, p, Outside::Extrapolate)
                    .unwrap_or_else(|e| panic!("{p}: extrapolated solve fails: {e}"));
                let nu = model.ideal_forward(&q).expect("fk");
                assert!(
                    !field.contains(&nu),
                    "{p}: refused, but its solution {nu} is inside"
                );
            }
            Err(e) => out.failures.push(format!("({}, {}): {e}", p.x, p.y)),
        }
    }
    out
}

/// The README's 200 targets: `plan --random 200 --seed 7 --region 160,540,210,390`.
fn readme_targets(model: &Scissor) -> Vec<Pose<2>> {
    random_targets(model, [160.0, 540.0], [210.0, 390.0], 200, 7)
}

#[test]
fn opposite_slider_offsets_of_one_millimetre_compensate_every_target() {
    let errors = ErrorParams {
        e1: -1.0,
        e2: 1.0,
        ..ErrorParams::default()
    };
    let real = Scissor::new(Geometry::paper_2015(), errors).expect("valid");
    let targets = readme_targets(&real.to_nominal());
    assert_eq!(targets.len(), 200);
    let r = held_out(&real, &targets);
    assert!(
        r.failures.is_empty(),
        "{} failures: {:?}",
        r.failures.len(),
        r.failures
    );
    assert_eq!(r.errors_um.len(), 200);
    let mean = r.errors_um.iter().sum::<f64>() / 200.0;
    let max = r.errors_um.iter().copied().fold(0.0, f64::max);
    eprintln!("e1 = -1, e2 = +1: held-out mean {mean} µm, max {max} µm");
    assert!(mean <= 0.05, "held-out mean {mean} µm (max {max} µm)");
}

/// One machine of the README's `tol.toml`: h1, h2, dl_* normal 0.05 mm; e1, e2 uniform
/// ±2 mm; s1, s2 normal 1e-4; γ normal 2e-4 rad. Machine `index` of stream `seed`.
fn readme_machine(seed: u64, index: u64) -> Scissor {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(index);
    let mut normal = |s: f64| Normal::new(0.0, s).expect("σ > 0").sample(&mut rng);
    let (h1, h2, s1, s2, gamma) = (
        normal(0.05),
        normal(0.05),
        normal(1e-4),
        normal(1e-4),
        normal(2e-4),
    );
    let dl: Vec<f64> = (0..6).map(|_| normal(0.05)).collect();
    let mut uniform = || 2.0 * (2.0 * rng.random::<f64>() - 1.0);
    let (e1, e2) = (uniform(), uniform());
    let errors = ErrorParams {
        h1,
        h2,
        e1,
        e2,
        s1,
        s2,
        gamma,
        dl_ac: dl[0],
        dl_cp: dl[1],
        dl_bc: dl[2],
        dl_cq: dl[3],
        dl_pe: dl[4],
        dl_qe: dl[5],
    };
    Scissor::new(Geometry::paper_2015(), errors).expect("valid")
}

/// Over `machines` machines: failures, mean and max held-out error (µm).
fn batch(machines: u64, seed: u64) -> (Vec<String>, f64, f64) {
    let (mut failures, mut sum, mut n, mut max) = (Vec::new(), 0.0, 0usize, 0.0f64);
    for index in 0..machines {
        let real = readme_machine(seed, index);
        let targets = random_targets(&real.to_nominal(), [160.0, 540.0], [210.0, 390.0], 200, index);
        let r = held_out(&real, &targets);
        failures.extend(r.failures.into_iter().map(|f| format!("machine {index}: {f}")));
        sum += r.errors_um.iter().sum::<f64>();
        n += r.errors_um.len();
        max = r.errors_um.iter().copied().fold(max, f64::max);
        assert!(
            r.errors_um.len() >= 150,
            "machine {index}: only {} targets inside",
            r.errors_um.len()
        );
    }
    (failures, sum / n as f64, max)
}

#[test]
fn twenty_machines_from_the_readme_tolerances_compensate_every_target() {
    let (failures, mean, max) = batch(20, 11);
    eprintln!(
        "20 machines: {} failures, held-out mean {mean} µm, max {max} µm",
        failures.len()
    );
    assert!(failures.is_empty(), "{} failures: {:?}", failures.len(), failures);
    assert!(mean <= 0.05, "held-out mean {mean} µm");
}

/// The must-hold of issue 11 over 1,000 machines; run with
/// `cargo test --release -p pkcal-sim --test compensation -- --ignored`.
#[test]
#[ignore = "1,000 machines: a release run of about a minute"]
fn a_thousand_machines_from_the_readme_tolerances_compensate_every_target() {
    let (failures, mean, max) = batch(1000, 12);
    eprintln!(
        "1000 machines: {} failures, held-out mean {mean} µm, max {max} µm",
        failures.len()
    );
    assert!(
        failures.is_empty(),
        "{} failures: {:?}",
        failures.len(),
        &failures[..failures.len().min(20)]
    );
    assert!(mean <= 0.05, "held-out mean {mean} µm");
}

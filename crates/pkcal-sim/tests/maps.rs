//! The measurement workflow's accuracy (issue 4): a map built from simulated measurements
//! of the paper-2015 real machine, evaluated with the real machine at 200 seeded random
//! targets that were not measured.

use pkcal_calib::maps::{FitReport, Method, Sample, Smoothing, fit_map};
use pkcal_calib::{ComponentStats, stats};
use pkcal_core::compensation::{Outside, compensate};
use pkcal_core::{Mechanism, Pose, Scissor};
use pkcal_sim::paths::{grid, random_targets};
use pkcal_sim::{Instrument, VirtualInstrument};

const REGION_X: [f64; 2] = [150.0, 550.0];
const REGION_Y: [f64; 2] = [200.0, 400.0];

fn measure(real: &Scissor, poses: &[Pose<2>], noise_um: f64, seed: u64) -> Vec<Sample> {
    let mut instrument = VirtualInstrument::new(Instrument { noise_um, repeats: 1 }, seed);
    poses
        .iter()
        .map(|p| {
            let command = real.ideal_inverse(p).expect("inside");
            Sample {
                command,
                measured: instrument.measure(&real.forward(&command).expect("fk")),
            }
        })
        .collect()
}

/// Error statistics (µm) at 200 random targets inside the map's region.
fn held_out(
    real: &Scissor,
    samples: &[Sample],
    method: Method,
    smoothing: Smoothing,
) -> (ComponentStats, FitReport) {
    let model = real.to_nominal();
    let (field, report) = fit_map(&model, samples, method, smoothing).expect("fits");
    let candidates = random_targets(&model, REGION_X, REGION_Y, 2000, 77);
    let targets: Vec<Pose<2>> = candidates
        .into_iter()
        .filter(|p| pkcal_core::compensation::solve_model_pose(&model, &field, p, Outside::Refuse).is_ok())
        .take(200)
        .collect();
    assert_eq!(targets.len(), 200);
    let errors = targets.iter().map(|p| {
        let q = compensate(&model, &field, p, Outside::Refuse).expect("inside");
        (real.forward(&q).expect("fk") - p).norm() * 1e3
    });
    (stats::ComponentStats::of(errors), report)
}

#[test]
fn noise_free_grid_21_reaches_hundredths_of_a_micrometre() {
    let real = Scissor::paper_2015();
    let (s, r) = held_out(
        &real,
        &measure(&real, &grid(REGION_X, REGION_Y, 21, 21), 0.0, 1),
        Method::Bicubic,
        Smoothing::Auto,
    );
    eprintln!("21x21 noise-free: {s:?} {r:?}");
    assert!(s.mean <= 0.01 && s.max <= 0.1, "{s:?}");
}

#[test]
fn noise_free_grid_11_reaches_a_tenth_of_a_micrometre() {
    let real = Scissor::paper_2015();
    let (s, r) = held_out(
        &real,
        &measure(&real, &grid(REGION_X, REGION_Y, 11, 11), 0.0, 1),
        Method::Bicubic,
        Smoothing::Auto,
    );
    eprintln!("11x11 noise-free: {s:?} {r:?}");
    assert!(s.mean <= 0.1, "{s:?}");
}

#[test]
fn noisy_grid_21_with_gcv_smoothing_beats_the_instruments_noise() {
    let real = Scissor::paper_2015();
    for seed in [1, 2] {
        let samples = measure(&real, &grid(REGION_X, REGION_Y, 21, 21), 5.0, seed);
        let (s, r) = held_out(&real, &samples, Method::Bicubic, Smoothing::Auto);
        eprintln!("21x21 sigma 5 seed {seed}: {s:?} {r:?}");
        assert!(s.mean <= 1.5, "{s:?}");
        assert!(
            r.lambda[0] > 0.0 && r.lambda[1] > 0.0,
            "GCV must smooth noisy data: {r:?}"
        );
        let (off, _) = held_out(&real, &samples, Method::Bicubic, Smoothing::Off);
        assert!(s.mean < off.mean, "smoothing must help: {s:?} vs {off:?}");
    }
}

#[test]
fn scattered_maps_on_random_measurement_poses() {
    let real = Scissor::paper_2015();
    let poses = random_targets(&real.to_nominal(), [140.0, 560.0], [190.0, 410.0], 441, 5);
    let (s0, r0) = held_out(
        &real,
        &measure(&real, &poses, 0.0, 1),
        Method::Scattered,
        Smoothing::Auto,
    );
    eprintln!("scattered 441 noise-free: {s0:?} {r0:?}");
    assert!(s0.mean <= 0.1, "{s0:?}");
    let (s5, r5) = held_out(
        &real,
        &measure(&real, &poses, 5.0, 1),
        Method::Scattered,
        Smoothing::Auto,
    );
    eprintln!("scattered 441 sigma 5: {s5:?} {r5:?}");
    assert!(s5.mean <= 2.5, "{s5:?}");
}

/// Noise-free samples of the paper's real machine at `poses`.
fn exact(poses: &[Pose<2>]) -> Vec<Sample> {
    measure(&Scissor::paper_2015(), poses, 0.0, 1)
}

#[test]
fn scattered_maps_refuse_poses_on_a_line() {
    let model = Scissor::paper_2015().to_nominal();
    let on_x_350: Vec<Pose<2>> = (0..441)
        .map(|k| Pose::<2>::new(350.0, 200.0 + 200.0 * f64::from(k) / 440.0))
        .collect();
    let diagonal: Vec<Pose<2>> = (0..441)
        .map(|k| {
            let t = f64::from(k) / 440.0;
            Pose::<2>::new(150.0 + 400.0 * t, 200.0 + 200.0 * t)
        })
        .collect();
    // Nearly on a line: 0.01 mm of zig-zag across 450 mm.
    let sliver: Vec<Pose<2>> = diagonal
        .iter()
        .enumerate()
        .map(|(k, p)| p + Pose::<2>::new(-0.005, 0.01) * if k % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    for (name, poses) in [("x = 350", on_x_350), ("diagonal", diagonal), ("sliver", sliver)] {
        let samples = exact(&poses);
        for smoothing in [Smoothing::Auto, Smoothing::Off] {
            let e = fit_map(&model, &samples, Method::Scattered, smoothing)
                .map(|(_, r)| r)
                .expect_err(name);
            assert!(e.to_string().contains("lie on a line"), "{name}: {e}");
        }
    }
    // A thin but genuine strip is still a map: 441 poses over 400 × 20 mm.
    let strip: Vec<Pose<2>> = grid([150.0, 550.0], [290.0, 310.0], 49, 9);
    assert!(fit_map(&model, &exact(&strip), Method::Scattered, Smoothing::Auto).is_ok());
}

#[test]
fn grid_fitters_refuse_grid_lines_that_are_not_distinct() {
    use pkcal_calib::maps::{GridFitter, spline_slope_operator};
    // Two grid lines at one position: the not-a-knot system is singular.
    let twice = [150.0, 170.0, 170.0, 190.0, 210.0];
    assert!(spline_slope_operator(&twice).is_err());
    assert!(spline_slope_operator(&[150.0, f64::NAN, 190.0, 210.0, 230.0]).is_err());
    let ys = [200.0, 210.0, 220.0, 230.0];
    assert!(GridFitter::new(&twice, &ys).is_err());
    assert!(GridFitter::new(&[150.0, 170.0, 190.0, 210.0], &ys).is_ok());
}

//! Gross errors among measurements (issues 7 and 11): all found, none missed, and no
//! false alarm on good data of machines drawn from the README's `tol.toml`, where the
//! error field is steep (e1, e2 uniform within ±2 mm), noise-free and at σ = 5 µm.

use pkcal_calib::maps::{Sample, find_outliers};
use pkcal_calib::outliers::{MAX_MEASUREMENTS, OutlierError};
use pkcal_core::scissor::{ErrorParams, Geometry};
use pkcal_core::{Mechanism, Pose, Scissor};
use pkcal_sim::paths::grid;
use pkcal_sim::{Instrument, VirtualInstrument};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// A machine drawn from the README's tol.toml: h, dl 0.05 mm, s 1e-4, γ 2e-4 (normal σ),
/// e1, e2 uniform within ±2 mm. Order of `ErrorParams::from_array`: h1 h2 e1 e2 s1 s2 γ dl×6.
fn tol_toml_machine(seed: u64) -> Scissor {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sigma = [
        0.05, 0.05, 0.0, 0.0, 1e-4, 1e-4, 2e-4, 0.05, 0.05, 0.05, 0.05, 0.05, 0.05,
    ];
    let mut e = [0.0; 13];
    for (k, s) in sigma.iter().enumerate() {
        e[k] = if k == 2 || k == 3 {
            2.0 * (2.0 * rng.random::<f64>() - 1.0)
        } else {
            Normal::new(0.0, *s).expect("σ > 0").sample(&mut rng)
        };
    }
    Scissor::new(Geometry::paper_2015(), ErrorParams::from_array(e)).expect("valid machine")
}

/// Measurements of `real` on an n×n grid over the README's region, commanded by the
/// nominal model's inverse.
fn measure(real: &Scissor, n: usize, noise_um: f64, seed: u64) -> Vec<Sample> {
    let nominal = real.to_nominal();
    let mut inst = VirtualInstrument::new(Instrument { noise_um, repeats: 1 }, seed);
    grid([150.0, 550.0], [200.0, 400.0], n, n)
        .iter()
        .map(|p| {
            let command = nominal.ideal_inverse(p).expect("inside");
            Sample {
                command,
                measured: inst.measure(&real.forward(&command).expect("fk")),
            }
        })
        .collect()
}

fn measured(seed: u64, noise_um: f64) -> (Scissor, Vec<Sample>) {
    let real = Scissor::paper_2015();
    let samples = measure(&real, 21, noise_um, seed);
    (real, samples)
}

/// Machines (of `machines` drawn) whose good measurements raise an alarm, with the
/// count of readings flagged.
fn false_alarms(machines: u64, n: usize, noise_um: f64) -> (usize, usize) {
    let mut alarmed = 0;
    let mut flagged = 0;
    for seed in 0..machines {
        let real = tol_toml_machine(seed);
        let samples = measure(&real, n, noise_um, seed + 1000);
        let found = find_outliers(&real.to_nominal(), &samples).expect("fits");
        if !found.is_empty() {
            alarmed += 1;
            flagged += found.len();
            eprintln!("machine {seed}, {n}×{n}, σ = {noise_um} µm: {found:?}");
        }
    }
    (alarmed, flagged)
}

fn assert_no_false_alarm(machines: u64) {
    for n in [11, 21] {
        for noise_um in [0.0, 5.0] {
            let (alarmed, flagged) = false_alarms(machines, n, noise_um);
            eprintln!(
                "{n}×{n}, σ = {noise_um} µm: {alarmed} of {machines} machines alarmed ({flagged} readings)"
            );
            assert_eq!(alarmed, 0, "{n}×{n}, σ = {noise_um} µm");
        }
    }
}

#[test]
fn good_data_of_tol_toml_machines_raise_no_alarm() {
    assert_no_false_alarm(20);
}

/// The must-hold, full size: `cargo test --release -p pkcal-sim --test outliers --
/// --ignored`.
#[test]
#[ignore = "full size: 200 machines × 4 cases, run in release"]
fn good_data_of_200_tol_toml_machines_raise_no_alarm() {
    assert_no_false_alarm(200);
}

#[test]
fn the_steep_e1_e2_machine_raises_no_alarm() {
    // Issue 11: noise-free, only e1 = −1, e2 = +1 mm; the x = 150 column was flagged.
    let mut e = [0.0; 13];
    e[2] = -1.0;
    e[3] = 1.0;
    let real = Scissor::new(Geometry::paper_2015(), ErrorParams::from_array(e)).expect("valid");
    for n in [11, 21] {
        let samples = measure(&real, n, 0.0, 1);
        let found = find_outliers(&real.to_nominal(), &samples).expect("fits");
        assert!(found.is_empty(), "{n}×{n}: {found:?}");
    }
}

/// Adds ten 1 mm blunders and swaps two rows; returns the indices spoilt, sorted.
fn spoil(samples: &mut [Sample]) -> Vec<usize> {
    let bad = [3usize, 50, 88, 140, 201, 222, 307, 350, 399, 440];
    for (k, i) in bad.iter().enumerate() {
        let angle = k as f64 * 0.7;
        samples[*i].measured += Pose::<2>::new(angle.cos(), angle.sin());
    }
    let (a, b) = (120usize, 260usize);
    samples.swap(a, b);
    // A swap exchanges the readings, not the commands.
    let command = samples[a].command;
    samples[a].command = samples[b].command;
    samples[b].command = command;
    let mut expected: Vec<usize> = bad.iter().copied().chain([a, b]).collect();
    expected.sort_unstable();
    expected
}

fn found_indices(model: &Scissor, samples: &[Sample]) -> Vec<usize> {
    find_outliers(model, samples)
        .expect("fits")
        .iter()
        .map(|o| o.index)
        .collect()
}

#[test]
fn one_millimetre_blunders_and_a_swapped_row_are_all_found() {
    for seed in [1, 2, 3] {
        let (real, mut samples) = measured(seed, 5.0);
        let model = real.to_nominal();
        assert!(
            found_indices(&model, &samples).is_empty(),
            "false alarm, seed {seed}"
        );
        let expected = spoil(&mut samples);
        assert_eq!(found_indices(&model, &samples), expected, "seed {seed}");
    }
}

#[test]
fn blunders_are_found_on_tol_toml_machines() {
    for seed in 0..10 {
        let real = tol_toml_machine(seed);
        let mut samples = measure(&real, 21, 5.0, seed + 1000);
        let expected = spoil(&mut samples);
        assert_eq!(
            found_indices(&real.to_nominal(), &samples),
            expected,
            "machine {seed}"
        );
    }
}

#[test]
fn the_prediction_of_a_blunder_is_the_truth_within_noise() {
    let (real, mut samples) = measured(4, 5.0);
    let truth = samples[201].measured;
    samples[201].measured += Pose::<2>::new(1.0, 0.0);
    let found = find_outliers(&real.to_nominal(), &samples).expect("fits");
    assert_eq!(found.len(), 1);
    assert!((found[0].residual - 1.0).abs() < 0.05, "{found:?}");
    // σ = 5 µm per axis: the prediction of 20 neighbours is within a few σ.
    assert!((found[0].predicted - truth).norm() < 0.03, "{found:?}");
}

#[test]
fn noise_free_measurements_raise_no_alarm() {
    let (real, samples) = measured(1, 0.0);
    assert!(
        find_outliers(&real.to_nominal(), &samples)
            .expect("fits")
            .is_empty()
    );
}

#[test]
fn ten_thousand_poses_are_checked_and_a_blunder_found() {
    let real = tol_toml_machine(7);
    let mut samples = measure(&real, 100, 5.0, 7);
    samples[5050].measured += Pose::<2>::new(0.0, 0.2);
    assert_eq!(found_indices(&real.to_nominal(), &samples), vec![5050]);
}

#[test]
fn too_many_measurements_are_refused_before_allocating() {
    // A slice of zero-sized views is not possible; a length check needs no data: use a
    // vector of the limit + 1 copies only when the limit is small. Here the check must come
    // before any per-measurement work, so a repeated sample (cheap to build) suffices.
    let (real, samples) = measured(1, 0.0);
    let many: Vec<Sample> = std::iter::repeat_n(samples[0], MAX_MEASUREMENTS + 1).collect();
    match find_outliers(&real.to_nominal(), &many) {
        Err(e @ OutlierError::TooMany { .. }) => {
            let text = e.to_string();
            assert!(text.contains(&format!("{}", MAX_MEASUREMENTS + 1)), "{text}");
            assert!(text.contains("MiB"), "{text}");
        }
        other => panic!("{other:?}"),
    }
}

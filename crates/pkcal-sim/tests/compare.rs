//! Which calibration removes which error (issue 5), with fixed seeds.

use pkcal_sim::compare::{CompareOptions, compare};
use pkcal_sim::{Scenario, Unmodelled};

fn noise_only(seed: u64) -> Scenario {
    Scenario {
        unmodelled: Unmodelled::default(),
        seed,
        ..Scenario::compare_2015()
    }
}

#[test]
fn with_noise_only_parametric_beats_nonparametric() {
    // 13 parameters from 882 noisy coordinates average the noise far better than a map.
    for seed in [1, 2] {
        let c = compare(&noise_only(seed), &CompareOptions::default()).expect("runs");
        assert_eq!(c.measured, 441);
        assert_eq!(c.targets, 200);
        assert!(c.uncalibrated.mean > 1000.0);
        assert!(c.parametric.mean < c.nonparametric.mean, "seed {seed}: {c:?}");
    }
}

#[test]
fn with_sag_and_waviness_the_map_beats_parametric_and_the_hybrid_beats_both() {
    // The built-in comparison: σ = 5 µm, sag 30 µm, rail waviness 10 µm over 300 mm. With
    // a 150 mm wavelength the map and the hybrid come out equal (both limited by the noise
    // they must follow to resolve the waves); the README says so.
    for seed in [1, 2] {
        let scenario = Scenario {
            seed,
            ..Scenario::compare_2015()
        };
        let c = compare(&scenario, &CompareOptions::default()).expect("runs");
        assert!(c.nonparametric.mean < c.parametric.mean, "seed {seed}: {c:?}");
        assert!(c.hybrid.mean < c.nonparametric.mean, "seed {seed}: {c:?}");
    }
}

#[test]
fn repeated_readings_lower_the_noise_by_the_square_root_of_their_number() {
    // Noise only: what is left after a parametric calibration is the measurement noise
    // propagated through the fit, proportional to σ/√R. 16 readings per pose must leave
    // about a quarter of one reading's error (a sixteenth if the instrument's average
    // were averaged again).
    let mut ratios = Vec::new();
    for seed in [1, 2, 3] {
        let one = compare(&noise_only(seed), &CompareOptions::default()).expect("runs");
        let mut scenario = noise_only(seed);
        scenario.instrument.repeats = 16;
        let sixteen = compare(&scenario, &CompareOptions::default()).expect("runs");
        ratios.push(one.parametric.mean / sixteen.parametric.mean);
        ratios.push(one.nonparametric.mean / sixteen.nonparametric.mean);
    }
    let mean = ratios.iter().sum::<f64>() / ratios.len() as f64;
    assert!(
        mean > 3.0 && mean < 5.5,
        "error ratio 1 vs 16 readings: {ratios:?}"
    );
}

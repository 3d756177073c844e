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

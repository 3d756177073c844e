//! Gross errors among 441 measurements (issue 7): all found, none missed, no false alarm
//! at σ = 5 µm.

use pkcal_calib::maps::{Sample, find_outliers};
use pkcal_core::{Mechanism, Pose, Scissor};
use pkcal_sim::paths::grid;
use pkcal_sim::{Instrument, VirtualInstrument};

fn measured(seed: u64, noise_um: f64) -> (Scissor, Vec<Sample>) {
    let real = Scissor::paper_2015();
    let mut inst = VirtualInstrument::new(Instrument { noise_um, repeats: 1 }, seed);
    let samples = grid([150.0, 550.0], [200.0, 400.0], 21, 21)
        .iter()
        .map(|p| {
            let command = real.ideal_inverse(p).expect("inside");
            Sample {
                command,
                measured: inst.measure(&real.forward(&command).expect("fk")),
            }
        })
        .collect();
    (real, samples)
}

#[test]
fn one_millimetre_blunders_and_a_swapped_row_are_all_found() {
    for seed in [1, 2, 3] {
        let (real, mut samples) = measured(seed, 5.0);
        let model = real.to_nominal();
        assert!(
            find_outliers(&model, &samples).expect("fits").is_empty(),
            "false alarm, seed {seed}"
        );
        // Ten readings off by 1 mm in various directions, and two rows swapped.
        let bad = [3usize, 50, 88, 140, 201, 222, 307, 350, 399, 440];
        for (k, i) in bad.iter().enumerate() {
            let angle = k as f64 * 0.7;
            samples[*i].measured += Pose::<2>::new(angle.cos(), angle.sin());
        }
        let (a, b) = (120usize, 260usize);
        let tmp = samples[a].measured;
        samples[a].measured = samples[b].measured;
        samples[b].measured = tmp;
        let found: Vec<usize> = find_outliers(&model, &samples)
            .expect("fits")
            .iter()
            .map(|o| o.index)
            .collect();
        let mut expected: Vec<usize> = bad.iter().copied().chain([a, b]).collect();
        expected.sort_unstable();
        assert_eq!(found, expected, "seed {seed}");
    }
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

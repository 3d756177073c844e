//! Stewart maps end to end in the library: a real hexapod (random geometric errors) plus
//! an unmodelled smooth error that its 48 parameters cannot represent, measured in full
//! pose; compensated by the map alone, by identification alone, and by the hybrid.

use pkcal_core::compensation::compensate;
use pkcal_core::stewart::pose_error;
use pkcal_core::testing::{SplitMix, random_machine};
use pkcal_core::{Command, Kind, Mechanism, Outside, Pose, Stewart};

use super::Smoothing;
use crate::ident::{IdentOptions, Observation, identify};
use crate::mapping::{MapMethod, error_samples, fit_map, unit_groups};

/// The error the parameters cannot represent, added in the pose chart: 30 µm and 6 mdeg
/// waves over 40 mm and 8° (a thermal bow of the legs, a wobbling joint).
fn unmodelled(p: &Pose<6>) -> Pose<6> {
    let (x, y, z) = (p[0] / 40.0, p[1] / 40.0, (p[2] - 350.0) / 40.0);
    let (a, b) = (p[3] / 8.0, p[4] / 8.0);
    Pose::<6>::new(
        0.030 * (x + b).sin() * y.cos(),
        0.030 * (y - a).sin() * z.cos(),
        0.020 * (x * y + z).cos(),
        0.006 * (a + z).sin(),
        0.006 * (b - x).cos(),
        0.004 * (x + y).sin(),
    )
}

/// The real machine: a hexapod with geometric errors, plus [`unmodelled`].
struct Real {
    geometric: Stewart,
}

impl Real {
    fn pose(&self, q: &Command<6>) -> Pose<6> {
        let p = self
            .geometric
            .forward(q)
            .expect("the real machine reaches the command");
        p + unmodelled(&p)
    }
}

/// Nominal poses about home in ±`mm` and ±`deg`.
fn region(nominal: &Stewart, n: usize, mm: f64, deg: f64, seed: u64) -> Vec<Pose<6>> {
    let home = nominal.geometry().home();
    let mut rng = SplitMix::new(seed);
    (0..n)
        .map(|_| Pose::<6>::from_fn(|d, _| home[d] + rng.range(-1.0, 1.0) * if d < 3 { mm } else { deg }))
        .collect()
}

/// Largest position (µm) and orientation (mdeg) error of the real machine over targets.
fn worst(real: &Real, targets: &[Pose<6>], command: impl Fn(&Pose<6>) -> Command<6>) -> (f64, f64) {
    targets.iter().fold((0.0_f64, 0.0_f64), |(p, o), t| {
        let e = pose_error(&real.pose(&command(t)), t);
        (
            p.max(e.fixed_rows::<3>(0).norm() * 1e3),
            o.max(e.fixed_rows::<3>(3).norm() * 1e3),
        )
    })
}

fn machines(seed: u64) -> (Stewart, Real) {
    let mut rng = SplitMix::new(seed);
    let geometric: Stewart = random_machine(&mut rng, 1.0);
    let nominal = geometric.nominal_model().expect("nominal");
    (nominal, Real { geometric })
}

fn measure(nominal: &Stewart, real: &Real, poses: &[Pose<6>]) -> Vec<(Command<6>, Pose<6>)> {
    poses
        .iter()
        .map(|p| {
            let q = nominal.ideal_inverse(p).expect("inside");
            (q, real.pose(&q))
        })
        .collect()
}

#[test]
fn the_hybrid_removes_an_error_identification_cannot_represent() {
    let (nominal, real) = machines(7);
    let groups = unit_groups::<6>(<Stewart as Kind<6, 6>>::INFO);
    let train = measure(&nominal, &real, &region(&nominal, 200, 20.0, 4.0, 1));
    let held = region(&nominal, 100, 16.0, 3.2, 2);
    let observations: Vec<Observation<6, 6>> = train
        .iter()
        .map(|(q, p)| Observation::full_pose(*q, *p, 1e-3))
        .collect();
    let identified = identify(&nominal, &observations, &IdentOptions::default())
        .expect("identifies")
        .machine;
    let alone = worst(&real, &held, |t| identified.inverse(t).expect("inside"));
    let samples = error_samples(&identified, &train).expect("placeable");
    let fit = fit_map(&samples, MapMethod::Scattered, Smoothing::Auto, groups).expect("fits");
    let hybrid = worst(&real, &held, |t| {
        compensate(&identified, &fit.field, t, Outside::Refuse).expect("compensates")
    });
    let uncalibrated = worst(&real, &held, |t| nominal.ideal_inverse(t).expect("inside"));
    eprintln!(
        "held-out worst: uncalibrated {:.1} µm / {:.2} mdeg, identified {:.2} µm / {:.3} mdeg, hybrid {:.3} µm / {:.4} mdeg",
        uncalibrated.0, uncalibrated.1, alone.0, alone.1, hybrid.0, hybrid.1
    );
    // Measured (seed 7): uncalibrated 363.5 µm / 134.5 mdeg, identified 2.74 µm / 4.00
    // mdeg (the 48 parameters absorb most of the positional waves, not the angular ones),
    // hybrid 0.39 µm / 0.093 mdeg.
    assert!(alone.0 > 1.0 && alone.1 > 2.0, "{alone:?}");
    assert!(hybrid.0 < 0.25 * alone.0, "{hybrid:?} vs {alone:?}");
    assert!(hybrid.1 < 0.05 * alone.1, "{hybrid:?} vs {alone:?}");
    assert!(uncalibrated.0 > 100.0, "{uncalibrated:?}");
}

#[test]
fn a_noise_free_map_alone_cuts_the_error_by_orders_of_magnitude_in_a_small_region() {
    let (nominal, real) = machines(8);
    let groups = unit_groups::<6>(<Stewart as Kind<6, 6>>::INFO);
    // ±5 mm and ±1°: a positioner's working region.
    let train = measure(&nominal, &real, &region(&nominal, 300, 5.0, 1.0, 3));
    let held = region(&nominal, 100, 4.0, 0.8, 4);
    let samples = error_samples(&nominal, &train).expect("placeable");
    let fit = fit_map(&samples, MapMethod::Scattered, Smoothing::Off, groups).expect("fits");
    assert!(fit.residual_rms_um < 1e-6, "{}", fit.residual_rms_um);
    let orientation = fit.orientation_mdeg.expect("a hexapod has angles");
    assert!(orientation.before_rms > 10.0 * orientation.residual_rms.max(1e-9));
    let before = worst(&real, &held, |t| nominal.ideal_inverse(t).expect("inside"));
    let after = worst(&real, &held, |t| {
        compensate(&nominal, &fit.field, t, Outside::Refuse).expect("compensates")
    });
    eprintln!(
        "map alone, held out: {:.1} µm / {:.2} mdeg before, {:.4} µm / {:.5} mdeg after",
        before.0, before.1, after.0, after.1
    );
    // Measured (seed 8): 806.5 µm / 115.8 mdeg before, 0.0061 µm / 0.0018 mdeg after.
    assert!(after.0 < 1e-4 * before.0, "{after:?} vs {before:?}");
    assert!(after.1 < 1e-4 * before.1, "{after:?} vs {before:?}");
}

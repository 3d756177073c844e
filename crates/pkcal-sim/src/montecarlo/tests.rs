//! Tests of the Monte Carlo run: reproducible, every target counted, honest failures.

use super::*;

fn tolerances() -> Tolerances {
    let mut params = [Tolerance::Exact; 13];
    params[0] = Tolerance::Normal(0.05);
    params[1] = Tolerance::Normal(0.05);
    params[2] = Tolerance::Uniform(2.0);
    params[3] = Tolerance::Uniform(2.0);
    for p in &mut params[7..13] {
        *p = Tolerance::Normal(0.05);
    }
    Tolerances {
        geometry: Geometry::paper_2015(),
        params,
    }
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("pool")
}

#[test]
fn same_result_with_one_and_two_threads() {
    let o = MonteCarloOptions {
        machines: 24,
        targets: 50,
        noise_um: 3.0,
        ..MonteCarloOptions::default()
    };
    let t = tolerances();
    let one = pool(1).install(|| run(&t, &o, &|| {})).expect("calibrated");
    let two = pool(2).install(|| run(&t, &o, &|| {})).expect("calibrated");
    assert_eq!(one, two);
    assert_eq!(one.calibrated + one.machine_failures.total(), 24);
}

#[test]
fn calibration_brings_the_targets_within_about_a_micrometre_noise_free() {
    let o = MonteCarloOptions {
        machines: 20,
        targets: 50,
        ..MonteCarloOptions::default()
    };
    let r = run(&tolerances(), &o, &|| {}).expect("calibrated");
    assert_eq!(r.machine_failures.total(), 0);
    // The only failures: targets whose solution the machine's error (up to ~4 mm)
    // moves outside the measured map; they are counted, not redrawn.
    let f = r.target_failures;
    assert_eq!(f.total(), f.outside_map, "{r:?}");
    assert!(f.outside_map <= 10, "{r:?}");
    assert_eq!(r.before.count, 1000);
    assert_eq!(r.after.count, 1000 - f.outside_map);
    assert!(r.before.p50 > 100.0, "{r:?}");
    // Over every target compensated (the hardest ones near the steep low-x edge
    // included; before issue 11 they were redrawn and the largest read < 1 µm).
    assert!(r.after.p99 < 1.0 && r.after.max < 1.5, "{r:?}");
    let complete = r.machine_max_after_um.iter().filter(|m| m.is_some()).count();
    assert_eq!(r.share_within(1.0), complete as f64 / 20.0);
}

#[test]
fn every_target_drawn_is_counted_and_failures_do_not_change_the_before_statistics() {
    // Targets over the whole measured region: a machine's error moves the solution of
    // a target near the edge outside the map, where it is refused. Noise-free, the
    // targets drawn do not depend on the map, so the errors before calibration must be
    // the same whether the map covers them or not.
    let t = tolerances();
    let wide = MonteCarloOptions {
        machines: 12,
        targets: 100,
        region: ([140.0, 560.0], [190.0, 410.0]),
        target_region: ([150.0, 550.0], [200.0, 400.0]),
        ..MonteCarloOptions::default()
    };
    let tight = MonteCarloOptions {
        region: ([150.0, 550.0], [200.0, 400.0]),
        ..wide.clone()
    };
    let w = run(&t, &wide, &|| {}).expect("calibrated");
    let n = run(&t, &tight, &|| {}).expect("calibrated");
    assert_eq!(w.target_failures.total(), 0, "{w:?}");
    assert!(n.target_failures.outside_map > 0, "{n:?}");
    assert_eq!(n.before, w.before);
    for r in [&w, &n] {
        assert_eq!(r.targets, 1200);
        assert_eq!(r.before.count, 1200);
        assert_eq!(r.after.count + r.target_failures.total(), 1200);
    }
    // A machine with a refused target is not within spec, however small its errors.
    let complete = n.machine_max_after_um.iter().filter(|m| m.is_some()).count();
    assert!(complete < 12);
    assert!((n.share_within(1e9) - complete as f64 / 12.0).abs() < 1e-15);
}

#[test]
fn no_machine_calibrated_is_an_error_not_a_perfect_batch() {
    let mut t = tolerances();
    // Pivot A metres off the rail and slider A metres off zero: no machine assembles
    // over the measured grid.
    t.params[0] = Tolerance::Uniform(5000.0);
    t.params[2] = Tolerance::Uniform(5000.0);
    let o = MonteCarloOptions {
        machines: 8,
        targets: 10,
        ..MonteCarloOptions::default()
    };
    match run(&t, &o, &|| {}) {
        Err(MonteCarloError::NoMachineCalibrated { machines, failures }) => {
            assert_eq!(machines, 8);
            assert_eq!(failures.total(), 8);
        }
        Ok(r) => panic!("a result from {} calibrated machines: {r:?}", r.calibrated),
        Err(e) => panic!("{e}"),
    }
}

#[test]
fn percentiles_by_nearest_rank() {
    let mut v: Vec<f64> = (1..=100).map(f64::from).collect();
    let p = Percentiles::of(&mut v);
    assert_eq!((p.p50, p.p95, p.p99, p.max), (50.0, 95.0, 99.0, 100.0));
    assert_eq!((p.count, p.mean), (100, 50.5));
}

//! The simulation of the linear delta and the Stewart platform through the generic layers.

use pkcal_core::{AnyMachine, find_kind};
use pkcal_sim::generic::{KindScenario, Layout, MapKind, Method, PosePath, compare_methods, run};

fn scenario(kind: &str) -> KindScenario {
    KindScenario::default_of(find_kind(kind).expect("registered")).expect("default")
}

fn noise_free(mut s: KindScenario) -> KindScenario {
    s.sensor.sigma.iter_mut().for_each(|v| *v = 0.0);
    s
}

#[test]
fn a_noise_free_map_of_a_delta_with_errors_cuts_the_held_out_error_by_orders_of_magnitude() {
    let mut s = noise_free(scenario("linear-delta"));
    s.plan.layout = Layout::Grid(vec![9, 9, 5]);
    let r = run(&s).expect("runs");
    assert_eq!(r.calibration_failure, None);
    let held = &r.sets[0];
    assert_eq!(held.points, 200);
    assert_eq!(held.before.failures.total() + held.after.failures.total(), 0);
    let (before, after) = (held.before.position.rms, held.after.position.rms);
    assert!(before > 100.0, "the errors are of a real machine: {before} µm");
    assert!(after < before * 1e-2, "before {before} µm, after {after} µm");
}

#[test]
fn identification_of_a_noise_free_delta_and_stewart_predicts_the_held_out_poses() {
    for kind in ["linear-delta", "stewart"] {
        let mut s = noise_free(scenario(kind));
        s.method = Method::Identify;
        if kind == "linear-delta" {
            s.plan.layout = Layout::Random { count: 80, seed: 5 };
        }
        let r = run(&s).expect("runs");
        assert_eq!(r.calibration_failure, None, "{kind}");
        let held = &r.sets[0];
        assert_eq!(held.after.failures.total(), 0, "{kind}");
        assert!(
            held.before.position.rms > 50.0,
            "{kind}: {:?}",
            held.before.position
        );
        // The truth is in the model: only the solver's tolerance remains.
        assert!(
            held.after.position.max < 1e-3,
            "{kind}: {:?}",
            held.after.position
        );
        for a in &held.after.axes {
            assert!(a.max < 1e-3, "{kind} {}: {a:?}", a.axis);
        }
    }
}

#[test]
fn the_stewart_default_identifies_and_only_a_grid_map_is_refused_with_the_reason() {
    let s = scenario("stewart");
    assert_eq!(s.method, Method::Identify);
    let r = run(&s).expect("runs");
    let held = &r.sets[0];
    // σ = 10 µm per position axis: the identified model is far better than the nominal.
    assert!(
        held.after.position.rms < 0.1 * held.before.position.rms,
        "{:?}",
        held.after.position
    );
    let outcomes = compare_methods(&s);
    let method = |m: Method| outcomes.iter().find(|o| o.method == m).expect("listed");
    let grid = method(Method::Map(MapKind::Bicubic));
    let reason = grid.result.as_ref().expect_err("no 6-D grid").to_string();
    assert!(
        reason.contains("6 coordinates") && reason.contains("117649 poses"),
        "{reason}"
    );
    // A 6-D RBF map of the 60 poses runs, and the hybrid is no worse than identification
    // alone by more than the noise (the identified model leaves only noise to map).
    let rbf = method(Method::Map(MapKind::Rbf))
        .result
        .as_ref()
        .expect("a 6-D rbf map");
    assert!(rbf.sets[0].after.position.rms < 0.5 * rbf.sets[0].before.position.rms);
    let hybrid = method(Method::Hybrid(MapKind::Rbf))
        .result
        .as_ref()
        .expect("a hybrid");
    let identified = method(Method::Identify).result.as_ref().expect("identified");
    assert!(
        hybrid.sets[0].after.position.rms < 1.5 * identified.sets[0].after.position.rms,
        "{:?} vs {:?}",
        hybrid.sets[0].after.position,
        identified.sets[0].after.position
    );
    assert!(
        outcomes
            .iter()
            .any(|o| o.method == Method::Identify && o.result.is_ok())
    );
}

#[test]
fn a_probe_measures_z_only_and_maps_do_not_apply_to_it() {
    let mut s = scenario("linear-delta");
    s.sensor.measured = vec![false, false, true];
    let err = run(&s).expect_err("a map needs x, y and z").to_string();
    assert!(err.contains("every pose coordinate"), "{err}");
    s.method = Method::Identify;
    let r = run(&s).expect("identifies from z");
    assert_eq!(r.sigma, vec![None, None, Some(0.01)]);
    assert_eq!(r.calibration_failure, None);
}

#[test]
fn the_same_seed_gives_the_same_result_and_another_seed_another() {
    let s = scenario("linear-delta");
    let a = run(&s).expect("runs");
    assert_eq!(a, run(&s).expect("runs"));
    let mut t = s.clone();
    t.sensor.seed += 1;
    assert_ne!(a.sets[0].after, run(&t).expect("runs").sets[0].after);
    let mut u = s;
    u.target_seed += 1;
    assert_ne!(a.sets[0].before, run(&u).expect("runs").sets[0].before);
}

#[test]
fn failures_are_counted_not_skipped() {
    let mut s = scenario("linear-delta");
    // A path from the centre to far outside the print radius: its outer points fail.
    s.paths.push(PosePath {
        name: "out".into(),
        from: vec![0.0, 0.0, 50.0],
        to: vec![1000.0, 0.0, 50.0],
        points: 11,
    });
    let r = run(&s).expect("runs");
    let path = &r.sets[1];
    assert_eq!(path.points, 11);
    assert!(path.before.failures.unreachable > 0);
    assert_eq!(path.before.evaluated + path.before.failures.total(), 11);
    assert_eq!(path.after.evaluated + path.after.failures.total(), 11);
    // A grid too coarse for a bicubic map: the calibration fails and every target counts.
    s.plan.layout = Layout::Grid(vec![2, 2, 2]);
    let r = run(&s).expect("runs");
    assert!(r.calibration_failure.is_some());
    assert_eq!(r.sets[0].after.failures.not_calibrated, r.sets[0].points);
    assert_eq!(r.sets[0].after.evaluated, 0);
}

#[test]
fn a_scenario_whose_lists_do_not_fit_the_kind_is_refused() {
    let mut s = scenario("linear-delta");
    s.sensor.sigma = vec![0.01; 2];
    assert!(run(&s).expect_err("2 σ for 3 axes").to_string().contains("sigma"));
    let mut s = scenario("linear-delta");
    s.machine = AnyMachine::default_of(find_kind("stewart").expect("kind")).expect("default");
    assert!(run(&s).is_err());
}

/// A delta probed for z alone at two heights, with and without caliper distances.
fn probed_delta(distances: Option<pkcal_sim::generic::DistancePlan>) -> KindScenario {
    let mut s = scenario("linear-delta");
    s.sensor.measured = vec![false, false, true];
    s.plan.layout = Layout::Grid(vec![7, 7, 2]);
    s.plan.region = Some(vec![[-80.0, 80.0], [-80.0, 80.0], [5.0, 100.0]]);
    s.method = Method::Identify;
    s.distances = distances;
    s
}

#[test]
fn distances_between_effector_positions_enter_the_identification_and_fix_what_heights_cannot() {
    let plan = pkcal_sim::generic::DistancePlan {
        count: 12,
        sigma_mm: 0.02,
        seed: 5,
    };
    let heights = run(&probed_delta(None)).expect("runs");
    let both = run(&probed_delta(Some(plan))).expect("runs");
    assert_eq!((heights.distances, both.distances), (0, 12));
    assert_eq!(both.calibration_failure, None);
    let rms = |r: &pkcal_sim::generic::KindResult| r.sets[0].after.position.rms;
    assert_eq!(both.sets[0].after.failures.total(), 0);
    // Heights cannot see the lengths in x and y (the arms, a common scale): from heights
    // alone the arms are held at nominal (`data_locks`, as `pkcal identify`); distances let
    // them be fitted, and the held-out error falls (393 → 360 µm rms on this printer).
    assert!(
        rms(&both) < 0.95 * rms(&heights),
        "with distances {} µm rms, heights alone {} µm",
        rms(&both),
        rms(&heights)
    );
    // Maps are fitted to poses: distances are refused, not ignored.
    let mut map = probed_delta(Some(plan));
    map.sensor.measured = vec![true; 3];
    map.method = Method::Map(MapKind::Rbf);
    let refused = run(&map).expect_err("a map cannot use distances");
    assert!(refused.to_string().contains("cannot use distances"), "{refused}");
}

//! The share within spec against a direct count over the machines, failures included, and
//! a sweep against single runs.

use pkcal_core::{AnyMachine, find_kind};

use super::*;
use crate::generic::MapKind;
use crate::montecarlo::Tolerance;

/// A delta batch: every error parameter uniform within ± `scale` × its typical value.
fn delta_batch(machines: usize, scale: f64, grid: Vec<usize>) -> (KindTolerances, KindMonteCarlo) {
    let info = find_kind("linear-delta").expect("ok");
    let nominal = AnyMachine::default_of(info).expect("ok");
    let params = info
        .params
        .iter()
        .map(|p| Tolerance::Uniform(scale * p.typical))
        .collect();
    let mut scenario = KindScenario::default_of(info).expect("ok");
    scenario.machine = nominal.clone();
    scenario.plan.layout = Layout::Grid(grid);
    scenario.method = Method::Map(MapKind::Bicubic);
    scenario.targets = 30;
    let mc = KindMonteCarlo {
        scenario,
        machines,
        seed: 11,
    };
    (KindTolerances { nominal, params }, mc)
}

#[test]
fn share_within_spec_is_a_count_over_all_machines() {
    let (t, mc) = delta_batch(8, 2.0, vec![5, 5, 4]);
    let r = run_montecarlo(&t, &mc).expect("ok");
    assert_eq!(r.machine_after_max_um.len(), 8);
    let finite: Vec<f64> = r.machine_after_max_um.iter().flatten().copied().collect();
    assert_eq!(finite.len(), r.succeeded);
    let mut sorted = finite.clone();
    sorted.sort_by(f64::total_cmp);
    // A spec at a machine's own error: that machine is within (≤), the worse ones not.
    let spec = sorted[sorted.len() / 2];
    let direct = finite.iter().filter(|v| **v <= spec).count();
    assert_eq!(r.share_within(spec), direct as f64 / 8.0);
    assert!(
        r.share_within(spec) > 0.0 && r.share_within(spec) < 1.0,
        "{}",
        r.share_within(spec)
    );
    // Everything within a huge spec only if nothing failed.
    assert_eq!(r.share_within(1e12), r.succeeded as f64 / 8.0);
    // The largest after-calibration error agrees with the percentiles.
    if r.succeeded == 8 {
        assert_eq!(r.after_max_um.max, sorted.last().copied());
    }
}

#[test]
fn failed_machines_are_out_of_spec() {
    let (t, mc) = delta_batch(3, 1.0, vec![5, 5, 4]);
    let mut r = run_montecarlo(&t, &mc).expect("ok");
    r.machine_after_max_um = vec![Some(1.0), None, Some(3.0), None];
    assert_eq!(r.share_within(2.0), 0.25);
    assert_eq!(r.share_within(5.0), 0.5);
    r.machine_after_max_um.clear();
    assert_eq!(r.share_within(5.0), 0.0);
}

#[test]
fn a_sweep_is_one_run_per_grid_on_the_same_machines() {
    let (t, mc) = delta_batch(3, 1.0, vec![5, 5, 4]);
    let grids = [
        (vec![4, 4, 4], Method::Map(MapKind::Bicubic)),
        (vec![3, 3, 2], Method::Map(MapKind::Rbf)),
    ];
    let rows = run_sweep(&t, &mc, &grids).expect("ok");
    assert_eq!(rows.len(), 2);
    assert_eq!((rows[0].poses, rows[1].poses), (64, 18));
    for (row, (grid, method)) in rows.iter().zip(&grids) {
        let mut one = mc.clone();
        one.scenario.plan.layout = Layout::Grid(grid.clone());
        one.scenario.method = *method;
        assert_eq!(row.result, run_montecarlo(&t, &one).expect("ok"));
        assert_eq!(&row.grid, grid);
    }
}

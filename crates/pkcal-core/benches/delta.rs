//! Per-pose cost of the linear delta's kinematics over 1000 positions spread over the
//! built-in printer's volume, on a real machine with errors of issue 13's size.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pkcal_core::delta::{ErrorParams, Geometry};
use pkcal_core::{Command, LinearDelta, Mechanism, Pose};

fn positions(m: &LinearDelta) -> Vec<Pose<3>> {
    let g = m.geometry();
    let mut out = Vec::new();
    for k in 0..10 {
        let z = g.min_z() + 0.8 * (g.limit_z() - g.min_z()) * f64::from(k) / 9.0;
        for i in 0..10 {
            let r = 0.95 * g.max_xy() * f64::from(i) / 9.0;
            for j in 0..10 {
                let phi = std::f64::consts::TAU * f64::from(j) / 10.0;
                out.push(Pose::<3>::new(r * phi.cos(), r * phi.sin(), z));
            }
        }
    }
    out
}

fn real_machine() -> LinearDelta {
    let errors = ErrorParams {
        radius: [0.3, -0.2, 0.1],
        angle_deg: [0.2, -0.3, 0.0],
        arm: [-0.25, 0.1, 0.3],
        endstop: [1.5, -0.7, 0.2],
        tilt_radial: [1e-3, -5e-4, 8e-4],
        tilt_tangential: [-7e-4, 1e-3, 2e-4],
        scale: [2e-3, -1e-3, 5e-4],
    };
    LinearDelta::new(Geometry::kossel_plus_2017(), errors).unwrap_or_else(|e| panic!("{e}"))
}

fn bench(c: &mut Criterion) {
    let m = real_machine();
    let targets = positions(&m);
    let commands: Vec<Command<3>> = targets.iter().filter_map(|p| m.inverse(p).ok()).collect();
    assert_eq!(commands.len(), targets.len(), "every position is reachable");
    let mut g = c.benchmark_group("delta");
    g.throughput(Throughput::Elements(targets.len() as u64));
    g.bench_function("ideal_inverse", |b| {
        b.iter(|| {
            targets
                .iter()
                .for_each(|p| drop(black_box(m.ideal_inverse(black_box(p)))))
        });
    });
    g.bench_function("ideal_forward", |b| {
        b.iter(|| {
            commands
                .iter()
                .for_each(|q| drop(black_box(m.ideal_forward(black_box(q)))))
        });
    });
    g.bench_function("inverse_real", |b| {
        b.iter(|| {
            targets
                .iter()
                .for_each(|p| drop(black_box(m.inverse(black_box(p)))))
        });
    });
    g.bench_function("forward_real", |b| {
        b.iter(|| {
            commands
                .iter()
                .for_each(|q| drop(black_box(m.forward(black_box(q)))))
        });
    });
    g.bench_function("jacobian_real", |b| {
        b.iter(|| {
            commands
                .iter()
                .for_each(|q| drop(black_box(m.jacobian(black_box(q)))))
        });
    });
    g.bench_function("param_jacobian", |b| {
        b.iter(|| {
            commands
                .iter()
                .for_each(|q| drop(black_box(m.param_jacobian(black_box(q)))))
        });
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

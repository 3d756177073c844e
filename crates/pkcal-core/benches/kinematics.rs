//! Per-pose cost of the scissor kinematics over 1024 poses spread across the workspace.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pkcal_core::{Command, Mechanism, Pose, Scissor};

fn poses(m: &Scissor) -> Vec<Pose<2>> {
    let [x0, x1] = m.geometry().x_range();
    let mut out = Vec::new();
    for i in 0..32 {
        let x = x0 + 1.0 + (x1 - x0 - 2.0) * f64::from(i) / 31.0;
        let Some([y0, y1]) = m.geometry().y_bounds_at(x) else {
            continue;
        };
        for j in 0..32 {
            out.push(Pose::<2>::new(
                x,
                y0 + 0.5 + (y1 - y0 - 1.0) * f64::from(j) / 31.0,
            ));
        }
    }
    out
}

fn bench(c: &mut Criterion) {
    let m = Scissor::paper_2015();
    let targets = poses(&m);
    let commands: Vec<Command<2>> = targets.iter().filter_map(|p| m.ideal_inverse(p).ok()).collect();
    let mut g = c.benchmark_group("scissor");
    g.throughput(Throughput::Elements(targets.len() as u64));
    g.bench_function("ideal_inverse", |b| {
        b.iter(|| {
            for p in &targets {
                black_box(m.ideal_inverse(black_box(p)).ok());
            }
        });
    });
    g.bench_function("ideal_forward", |b| {
        b.iter(|| {
            for q in &commands {
                black_box(m.ideal_forward(black_box(q)).ok());
            }
        });
    });
    g.bench_function("forward_real", |b| {
        b.iter(|| {
            for q in &commands {
                black_box(m.forward(black_box(q)).ok());
            }
        });
    });
    g.bench_function("inverse_real_newton", |b| {
        b.iter(|| {
            for p in &targets {
                black_box(m.inverse(black_box(p)).ok());
            }
        });
    });
    g.bench_function("jacobian_real", |b| {
        b.iter(|| {
            for q in &commands {
                black_box(m.jacobian(black_box(q)).ok());
            }
        });
    });
    g.bench_function("param_jacobian", |b| {
        b.iter(|| {
            for q in &commands {
                black_box(m.param_jacobian(black_box(q)).ok());
            }
        });
    });
    g.finish();

    // Structure-of-arrays batches over the same poses.
    let xs: Vec<f64> = targets.iter().map(|p| p.x).collect();
    let ys: Vec<f64> = targets.iter().map(|p| p.y).collect();
    let (mut d1, mut d2) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
    let (mut fx, mut fy) = (vec![0.0; xs.len()], vec![0.0; xs.len()]);
    let mut g = c.benchmark_group("batch");
    g.throughput(Throughput::Elements(xs.len() as u64));
    g.bench_function("ideal_inverse", |b| {
        b.iter(|| pkcal_core::batch::ideal_inverse(&m, [black_box(&xs), black_box(&ys)], [&mut d1, &mut d2]));
    });
    g.bench_function("forward_real", |b| {
        b.iter(|| pkcal_core::batch::forward(&m, [black_box(&d1), black_box(&d2)], [&mut fx, &mut fy]));
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

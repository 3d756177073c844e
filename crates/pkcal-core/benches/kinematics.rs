//! Per-pose cost of the scissor kinematics over 1024 poses spread across the workspace, and
//! of the batch forward kinematics over 4096 (the lane-parallel kernel against the scalar
//! loop it replaces, in the same binary so that the two can be timed alternately).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pkcal_core::{Command, Mechanism, Pose, Scissor};

fn poses(m: &Scissor, side: u32) -> Vec<Pose<2>> {
    let [x0, x1] = m.geometry().x_range();
    let mut out = Vec::new();
    let last = f64::from(side - 1);
    for i in 0..side {
        let x = x0 + 1.0 + (x1 - x0 - 2.0) * f64::from(i) / last;
        let Some([y0, y1]) = m.geometry().y_bounds_at(x) else {
            continue;
        };
        for j in 0..side {
            out.push(Pose::<2>::new(
                x,
                y0 + 0.5 + (y1 - y0 - 1.0) * f64::from(j) / last,
            ));
        }
    }
    out
}

fn bench(c: &mut Criterion) {
    let m = Scissor::paper_2015();
    let targets = poses(&m, 32);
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

/// The batch forward kinematics of 4096 commands: the scalar loop (`Mechanism::forward` pose
/// by pose, what `batch::forward` was), the lane kernel over columns and over rows, and
/// `Scissor::forward_lanes` at 2 and 8 lanes (the kernel uses `LANES`).
fn batch_4096(c: &mut Criterion) {
    let m = Scissor::paper_2015();
    let commands: Vec<Command<2>> = poses(&m, 64)
        .iter()
        .filter_map(|p| m.ideal_inverse(p).ok())
        .collect();
    let d1: Vec<f64> = commands.iter().map(|q| q.x).collect();
    let d2: Vec<f64> = commands.iter().map(|q| q.y).collect();
    let rows: Vec<f64> = commands.iter().flat_map(|q| [q.x, q.y]).collect();
    let n = d1.len();
    let (mut x, mut y, mut out) = (vec![0.0; n], vec![0.0; n], vec![0.0; 2 * n]);
    let mut g = c.benchmark_group("batch4096");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("scalar_loop", |b| {
        b.iter(|| {
            for k in 0..n {
                let p = m.forward(&Command::<2>::new(black_box(d1[k]), d2[k]));
                if let Ok(p) = p {
                    (x[k], y[k]) = (p.x, p.y);
                }
            }
        });
    });
    g.bench_function("forward_batch", |b| {
        b.iter(|| m.forward_batch([black_box(&d1), black_box(&d2)], [&mut x, &mut y]));
    });
    g.bench_function("forward_rows", |b| {
        b.iter(|| m.forward_rows(black_box(&rows), &mut out));
    });
    g.bench_function("lanes2", |b| {
        b.iter(|| lanes::<2>(&m, black_box(&d1), &d2, &mut x))
    });
    g.bench_function("lanes8", |b| {
        b.iter(|| lanes::<8>(&m, black_box(&d1), &d2, &mut x))
    });
    g.finish();
}

/// `forward_lanes::<L>` on whole groups of L commands, x only.
fn lanes<const L: usize>(m: &Scissor, d1: &[f64], d2: &[f64], x: &mut [f64]) {
    for ((q1, q2), out) in d1
        .chunks_exact(L)
        .zip(d2.chunks_exact(L))
        .zip(x.chunks_exact_mut(L))
    {
        let l1: [f64; L] = core::array::from_fn(|i| q1[i]);
        let l2: [f64; L] = core::array::from_fn(|i| q2[i]);
        if let Some([px, _]) = m.forward_lanes(&l1, &l2) {
            out.copy_from_slice(&px);
        }
    }
}

criterion_group!(benches, bench, batch_4096);
criterion_main!(benches);

//! Per-pose cost of the Stewart platform's kinematics over 1024 poses around home (±40 mm,
//! ±10°) of the real-sized machine with errors of 0.1 mm on its joints.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pkcal_core::{Command, Mechanism, Pose, Stewart, StewartErrors, StewartGeometry};

/// A reproducible value in [−1, 1) for index i and coordinate k.
fn spread(i: usize, k: usize) -> f64 {
    ((i * 7 + k * 13) as f64 * 0.618_033_988_749_895).fract() * 2.0 - 1.0
}

fn machine() -> Stewart {
    let mut errors = [0.0; 48];
    for (k, e) in errors.iter_mut().enumerate() {
        *e = spread(k, 3) * if k < 42 { 0.1 } else { 1e-4 };
    }
    Stewart::new(StewartGeometry::real_sized(), StewartErrors::from_array(&errors))
        .unwrap_or_else(|e| panic!("{e}"))
}

fn poses(m: &Stewart) -> Vec<Pose<6>> {
    let home = m.geometry().home();
    (0..1024)
        .map(|i| {
            let s = |k| spread(i, k);
            home + Pose::<6>::new(
                40.0 * s(1),
                40.0 * s(2),
                40.0 * s(3),
                10.0 * s(4),
                10.0 * s(5),
                10.0 * s(6),
            )
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let m = machine();
    let targets = poses(&m);
    let commands: Vec<Command<6>> = targets.iter().filter_map(|p| m.legs(p).ok()).collect();
    // Guesses 1 mm and 1° off in every coordinate (signs varying).
    let guesses: Vec<Pose<6>> = targets
        .iter()
        .enumerate()
        .map(|(i, p)| p + Pose::<6>::from_fn(|k, _| spread(i, k + 7).signum()))
        .collect();
    let mut g = c.benchmark_group("stewart");
    g.throughput(Throughput::Elements(targets.len() as u64));
    g.bench_function("ideal_inverse", |b| {
        b.iter(|| {
            for p in &targets {
                black_box(m.ideal_inverse(black_box(p)).ok());
            }
        });
    });
    g.bench_function("inverse_real", |b| {
        b.iter(|| {
            for p in &targets {
                black_box(m.inverse(black_box(p)).ok());
            }
        });
    });
    g.bench_function("forward_from_1mm_1deg_guess", |b| {
        b.iter(|| {
            for (q, guess) in commands.iter().zip(&guesses) {
                black_box(m.forward_from(black_box(q), black_box(guess)).ok());
            }
        });
    });
    g.bench_function("forward_from_home", |b| {
        b.iter(|| {
            for q in &commands {
                black_box(m.forward(black_box(q)).ok());
            }
        });
    });
    g.bench_function("jacobian_at_pose", |b| {
        b.iter(|| {
            for p in &targets {
                black_box(m.jacobian_at(black_box(p)).ok());
            }
        });
    });
    g.bench_function("jacobian_of_command", |b| {
        b.iter(|| {
            for q in &commands {
                black_box(m.jacobian(black_box(q)).ok());
            }
        });
    });
    g.bench_function("param_jacobian_at_pose", |b| {
        b.iter(|| {
            for p in &targets {
                black_box(m.param_jacobian_at(black_box(p)).ok());
            }
        });
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

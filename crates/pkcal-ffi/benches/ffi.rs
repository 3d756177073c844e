//! The Rust side of the C-versus-Rust comparison (examples/c/bench.c runs the same
//! workload from C): `pkcal_compensate`'s work per target, called as Rust
//! (pkcal-core directly) and through the C ABI, and batch forward kinematics per pose,
//! as the pkcal-core batch kernel (columns), as the Rust call `pkcal_forward_batch` makes
//! (`Mechanism::forward` row after row on the same row-major buffer) and through
//! `pkcal_forward_batch`. examples/probe.rs runs the same workloads for callgrind.
//!
//! The workload: the paper's machine, a bicubic map from a 21 × 21 grid over
//! [150, 550] × [200, 400] mm, 1000 targets of a Weyl sequence over
//! [160, 540] × [210, 390] mm (the same formula as bench.c), and the 10 000 ideal commands
//! of 10 000 such targets for the forward batch.
#![allow(missing_docs, unsafe_code)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pkcal_calib::maps::Method;
use pkcal_core::compensation::{Outside, compensate};
use pkcal_core::{Command, Mechanism, Pose, Scissor};
use pkcal_ffi::*;

/// Target k of the Weyl sequence shared with bench.c.
fn target(k: usize) -> [f64; 2] {
    let k = k as f64;
    [
        160.0 + 380.0 * (k * 0.618_033_988_749_894_9).fract(),
        210.0 + 180.0 * (k * 0.414_213_562_373_095_1).fract(),
    ]
}

fn bench_compensate(c: &mut Criterion) {
    let nominal = Scissor::paper_2015().to_nominal();
    let text = common::map_json(&nominal, &Scissor::paper_2015(), Method::Bicubic, 21, 21);
    let loaded = pkcal_io::map::load_map("bench", &text, &nominal).expect("map");
    let machine = common::load_machine(&common::machine_text(&nominal)).expect("machine");
    let map = common::load_map(&text, machine).expect("map");
    let targets: Vec<[f64; 2]> = (0..1000).map(target).collect();
    let (model, field) = (&loaded.machine, &loaded.field);
    let mut g = c.benchmark_group("compensate");
    g.throughput(Throughput::Elements(targets.len() as u64));
    g.bench_function("rust", |b| {
        b.iter(|| {
            for t in &targets {
                let p = Pose::<2>::from_column_slice(black_box(t));
                let q = model
                    .check_pose(&p)
                    .ok()
                    .and_then(|()| compensate(model, field, &p, Outside::Refuse).ok())
                    .filter(|q| model.check_command(q).is_ok());
                black_box(q);
            }
        });
    });
    g.bench_function("c_abi", |b| {
        let mut q = [0.0; 2];
        b.iter(|| {
            for t in &targets {
                // SAFETY: live handles; buffers valid for their lengths.
                let s =
                    unsafe { pkcal_compensate(map, machine, black_box(t).as_ptr(), 2, q.as_mut_ptr(), 2, 0) };
                black_box((s, q));
            }
        });
    });
    g.finish();
}

fn bench_forward_batch(c: &mut Criterion) {
    let real = Scissor::paper_2015();
    let machine = common::load_machine(&common::machine_text(&real)).expect("machine");
    let n = 10_000;
    let commands: Vec<[f64; 2]> = (0..n)
        .map(|k| {
            let q = real.ideal_inverse(&Pose::<2>::from(target(k))).expect("inside");
            [q.x, q.y]
        })
        .collect();
    let (d1, d2): (Vec<f64>, Vec<f64>) = commands.iter().map(|q| (q[0], q[1])).unzip();
    let flat: Vec<f64> = commands.iter().flatten().copied().collect();
    let (mut x, mut y, mut poses) = (vec![0.0; n], vec![0.0; n], vec![0.0; 2 * n]);
    let mut rows = vec![0.0; 2 * n];
    let mut g = c.benchmark_group("forward_batch");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("rust_kernel", |b| {
        b.iter(|| {
            black_box(
                pkcal_core::batch::forward(&real, [black_box(&d1[..]), &d2[..]], [&mut x[..], &mut y[..]])
                    .is_ok(),
            )
        });
    });
    g.bench_function("rust_rows", |b| {
        b.iter(|| {
            for (q, p) in black_box(&flat).chunks_exact(2).zip(rows.chunks_exact_mut(2)) {
                let Ok(v) = real.forward(&Command::<2>::new(q[0], q[1])) else {
                    break;
                };
                p.copy_from_slice(v.as_slice());
            }
            black_box(&mut rows);
        });
    });
    g.bench_function("c_abi", |b| {
        let mut done = 0;
        b.iter(|| {
            // SAFETY: live handle; buffers valid for their lengths.
            let s = unsafe {
                pkcal_forward_batch(
                    machine,
                    n,
                    black_box(flat.as_ptr()),
                    flat.len(),
                    poses.as_mut_ptr(),
                    poses.len(),
                    &mut done,
                )
            };
            black_box(s)
        });
    });
    g.finish();
    // All three give the same poses.
    assert!((0..n).all(|k| poses[2 * k] == x[k] && poses[2 * k + 1] == y[k]));
    assert_eq!(poses, rows);
}

criterion_group!(benches, bench_compensate, bench_forward_batch);
criterion_main!(benches);

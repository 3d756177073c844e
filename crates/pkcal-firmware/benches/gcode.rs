//! Cost of G-code pre-compensation per move: a slicer-style program of 10,000 extruding
//! moves (circles and zig-zags over 25 layers), rewritten with the identity map (the
//! parsing and writing alone) and with a real delta's pre-compensation at 1 µm.

use std::fmt::Write;
use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pkcal_core::delta::{ErrorParams, Geometry};
use pkcal_core::{Command, LinearDelta, Mechanism, Pose};
use pkcal_firmware::{Home, Options, precompensate};

fn program() -> (String, usize) {
    let mut g = String::from("G28\nG90\nM82\nG92 E0\n");
    let (mut e, mut moves) = (0.0, 0);
    for layer in 0..25 {
        let z = 0.2 + 0.2 * f64::from(layer);
        let _ = writeln!(g, ";LAYER:{layer}\nG0 X90 Y0 Z{z:.2} F9000");
        moves += 1;
        for k in 1..=399 {
            let a = std::f64::consts::TAU * f64::from(k) / 400.0;
            let r = if k % 2 == 0 { 90.0 } else { 60.0 };
            e += 0.05;
            let _ = writeln!(g, "G1 X{:.3} Y{:.3} E{e:.5} F1800", r * a.cos(), r * a.sin());
            moves += 1;
        }
    }
    (g, moves)
}

fn real_printer() -> LinearDelta {
    let errors = ErrorParams {
        radius: [0.3, -0.2, 0.1],
        angle_deg: [0.25, -0.3, 0.1],
        arm: [-0.25, 0.1, 0.3],
        endstop: [1.5, -0.7, 0.2],
        tilt_radial: [1e-3, -5e-4, 8e-4],
        tilt_tangential: [-7e-4, 1e-3, 2e-4],
        scale: [2e-3, -1e-3, 5e-4],
    };
    LinearDelta::new(Geometry::kossel_plus_2017(), errors).unwrap_or_else(|e| panic!("{e}"))
}

fn bench(c: &mut Criterion) {
    let (text, moves) = program();
    let real = real_printer();
    let zero = Command::<3>::zeros();
    let home = Home {
        intended: real
            .forward(&zero)
            .map(Into::into)
            .unwrap_or_else(|e| panic!("{e}")),
        told: real
            .ideal_forward(&zero)
            .map(Into::into)
            .unwrap_or_else(|e| panic!("{e}")),
    };
    let options = Options {
        tolerance: 1e-3,
        home: Some(home),
        ..Options::default()
    };
    let mut g = c.benchmark_group("gcode");
    g.throughput(Throughput::Elements(moves as u64));
    g.sample_size(20);
    g.bench_function("identity", |b| {
        b.iter(|| precompensate(black_box(&text), &options, Ok::<_, String>).map(|r| r.pieces));
    });
    g.bench_function("delta_precompensation", |b| {
        b.iter(|| {
            precompensate(black_box(&text), &options, |p| {
                let q = real.inverse(&Pose::<3>::from(p))?;
                real.ideal_forward(&q).map(Into::into)
            })
            .map(|r| r.pieces)
        });
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

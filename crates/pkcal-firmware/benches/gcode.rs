//! Cost of G-code pre-compensation per move: a slicer-style program of 10,000 extruding
//! moves (circles and zig-zags over 25 layers), rewritten with the identity map (the
//! parsing and writing alone) and with a real delta's pre-compensation at 1 µm; and 10⁶
//! such moves (2,500 layers) streamed as `pkcal gcode` does: fed in blocks of 1 MiB of
//! whole lines, each block's output written to a sink (here: counted and dropped) once
//! it holds 1 MiB.

use std::fmt::Write;
use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use pkcal_core::delta::{ErrorParams, Geometry};
use pkcal_core::{Command, KinematicsError, LinearDelta, Mechanism, Pose};
use pkcal_firmware::precompensate::Rewriter;
use pkcal_firmware::{Home, Options, precompensate};

/// Bytes fed at a time and written at a time, as the CLI.
const BLOCK: usize = 1 << 20;

fn program(layers: u32) -> (String, usize) {
    let mut g = String::from("G28\nG90\nM82\nG92 E0\n");
    let (mut e, mut moves) = (0.0, 0);
    for layer in 0..layers {
        let z = 0.2 + 0.2 * f64::from(layer % 200);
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

/// The program cut after the last line break of every block of `BLOCK` bytes.
fn blocks(text: &str) -> Vec<&str> {
    let mut blocks = Vec::new();
    let mut rest = text;
    while rest.len() > BLOCK {
        let cut = rest[..BLOCK].rfind('\n').map_or(rest.len(), |i| i + 1);
        let (block, tail) = rest.split_at(cut);
        blocks.push(block);
        rest = tail;
    }
    blocks.push(rest);
    blocks
}

/// The streamed rewrite of `blocks`; returns the bytes written.
fn stream<F, E>(blocks: &[&str], options: &Options, map: F) -> Result<usize, pkcal_firmware::GcodeError>
where
    F: FnMut([f64; 3]) -> Result<[f64; 3], E>,
    E: core::fmt::Display,
{
    let mut rewriter = Rewriter::new(options, map);
    let (mut out, mut written) = (Vec::with_capacity(2 * BLOCK), 0);
    for block in blocks {
        rewriter.rewrite(block, &mut out)?;
        if out.len() >= BLOCK {
            written += black_box(&out).len();
            out.clear();
        }
    }
    Ok(written + black_box(&out).len())
}

fn bench(c: &mut Criterion) {
    let (text, moves) = program(25);
    let real = real_printer();
    let zero = Command::<3>::zeros();
    let at_switches = |p: Result<Pose<3>, _>| {
        p.map(Into::into)
            .unwrap_or_else(|e: KinematicsError| panic!("{e}"))
    };
    let home = Home {
        intended: at_switches(real.forward(&zero)),
        told: at_switches(real.ideal_forward(&zero)),
    };
    let options = Options {
        tolerance: 1e-3,
        home: Some(home),
        ..Options::default()
    };
    // The identity map needs a home that is the same point in both frames.
    let plain = Options {
        home: Some(Home {
            intended: home.told,
            told: home.told,
        }),
        ..options
    };
    let delta_map = |p: [f64; 3]| {
        let q = real.inverse(&Pose::<3>::from(p))?;
        real.ideal_forward(&q).map(Into::into)
    };
    // Measure the work, not an early refusal.
    let identity = precompensate(&text, &plain, Ok::<_, String>).unwrap_or_else(|e| panic!("{e}"));
    let compensated = precompensate(&text, &options, delta_map).unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "{moves} moves: identity {} pieces; delta at 1 µm {} pieces (at most {} per move)",
        identity.pieces, compensated.pieces, compensated.most_pieces
    );
    let mut g = c.benchmark_group("gcode");
    g.throughput(Throughput::Elements(moves as u64));
    g.sample_size(20);
    g.bench_function("identity", |b| {
        b.iter(|| precompensate(black_box(&text), &plain, Ok::<_, String>).map(|r| r.pieces));
    });
    g.bench_function("delta_precompensation", |b| {
        b.iter(|| precompensate(black_box(&text), &options, delta_map).map(|r| r.pieces));
    });
    g.finish();

    let (million, moves) = program(2_500);
    let cut = blocks(&million);
    let mut g = c.benchmark_group("gcode_million");
    g.throughput(Throughput::Elements(moves as u64));
    g.sample_size(10);
    g.bench_function("delta_precompensation_streamed", |b| {
        b.iter(|| stream(black_box(&cut), &options, delta_map));
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);

//! Times G-code pre-compensation of a large slicer-style program: `cargo run --release -p
//! pkcal-firmware --example gcode_million [MOVES]` (default 10⁶ moves: circles and
//! zig-zags of 400 moves per layer) with a real delta's pre-compensation at 1 µm, as the
//! benchmark `gcode` does. Prints moves, pieces and the wall time of the rewrite alone;
//! with a second argument FILE, writes the rewritten program there; with `-` as the second
//! argument, only generates the program (to subtract its cost from the process's CPU time).

use std::fmt::Write;
use std::time::Instant;

use pkcal_core::delta::{ErrorParams, Geometry};
use pkcal_core::{Command, LinearDelta, Mechanism, Pose};
use pkcal_firmware::{Home, Options, precompensate};

fn program(moves: usize) -> String {
    let mut g = String::from("G28\nG90\nM82\nG92 E0\n");
    let (mut e, mut written, mut layer) = (0.0, 0, 0u32);
    while written < moves {
        let z = 0.2 + 0.2 * f64::from(layer % 200);
        let _ = writeln!(g, ";LAYER:{layer}\nG0 X90 Y0 Z{z:.2} F9000");
        written += 1;
        for k in 1..=399 {
            if written == moves {
                break;
            }
            let a = std::f64::consts::TAU * f64::from(k) / 400.0;
            let r = if k % 2 == 0 { 90.0 } else { 60.0 };
            e += 0.05;
            let _ = writeln!(g, "G1 X{:.3} Y{:.3} E{e:.5} F1800", r * a.cos(), r * a.sin());
            written += 1;
        }
        layer += 1;
    }
    g
}

fn main() {
    let moves: usize = std::env::args().nth(1).map_or(1_000_000, |a| {
        a.parse().unwrap_or_else(|_| panic!("MOVES: a count, not {a}"))
    });
    let text = program(moves);
    let errors = ErrorParams {
        radius: [0.3, -0.2, 0.1],
        angle_deg: [0.25, -0.3, 0.1],
        arm: [-0.25, 0.1, 0.3],
        endstop: [1.5, -0.7, 0.2],
        tilt_radial: [1e-3, -5e-4, 8e-4],
        tilt_tangential: [-7e-4, 1e-3, 2e-4],
        scale: [2e-3, -1e-3, 5e-4],
    };
    let real = LinearDelta::new(Geometry::kossel_plus_2017(), errors).unwrap_or_else(|e| panic!("{e}"));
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
    if std::env::args().nth(2).as_deref() == Some("-") {
        println!("generated {} bytes", text.len());
        return;
    }
    let start = Instant::now();
    let rewrite = precompensate(&text, &options, |p: [f64; 3]| {
        let q = real.inverse(&Pose::<3>::from(p))?;
        real.ideal_forward(&q).map(<[f64; 3]>::from)
    })
    .unwrap_or_else(|e| panic!("{e}"));
    let seconds = start.elapsed().as_secs_f64();
    println!(
        "{} moves -> {} pieces ({} bytes) in {seconds:.3} s ({:.3} µs per move)",
        rewrite.moves,
        rewrite.pieces,
        rewrite.text.len(),
        seconds * 1e6 / rewrite.moves as f64
    );
    if let Some(path) = std::env::args().nth(2).filter(|p| p != "-") {
        std::fs::write(&path, &rewrite.text).unwrap_or_else(|e| panic!("{path}: {e}"));
    }
}

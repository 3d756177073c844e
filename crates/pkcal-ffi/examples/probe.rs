//! The workload of benches/ffi.rs as a plain program, for instruction counts under
//! callgrind (which the load of a shared machine does not change):
//!
//! ```sh
//! cargo build --release -p pkcal-ffi --example probe
//! valgrind --tool=callgrind --callgrind-out-file=/dev/null target/release/examples/probe MODE REPS
//! ```
//!
//! MODE: `compensate-rust` (the Rust calls `pkcal_compensate` makes: check the target,
//! `pkcal_core::compensation::compensate`, check the command), `compensate-c`
//! (`pkcal_compensate`), `forward-kernel` (`pkcal_core::batch::forward`, columns),
//! `forward-rows` (`Mechanism::forward` row after row on the row-major buffer that
//! `pkcal_forward_batch` reads: the Rust call it makes), `forward-c`
//! (`pkcal_forward_batch`). REPS: how often the whole set runs. The cost of one item is the
//! difference of the counts at two REPS divided by the difference of the items; loading
//! and the map's fit cancel out.
//!
//! `probe write DIR` writes the workload's files instead (DIR/nominal.toml, DIR/map.json,
//! DIR/real.toml): what examples/c/bench.sh times from C, so that the C figures are of the
//! very machine and map of the Rust bench.
#![allow(missing_docs, unsafe_code)]

#[path = "../tests/common/mod.rs"]
mod common;

use std::hint::black_box;

use pkcal_calib::maps::Method;
use pkcal_core::compensation::{Outside, compensate};
use pkcal_core::{Mechanism, Pose, Scissor};
use pkcal_ffi::{PkcalStatus, pkcal_compensate, pkcal_forward_batch};

/// Targets per set of the compensation, poses per batch of the forward kinematics.
const TARGETS: usize = 1000;
const POSES: usize = 10_000;

/// Target k of the Weyl sequence shared with bench.c and benches/ffi.rs.
fn target(k: usize) -> [f64; 2] {
    let k = k as f64;
    [
        160.0 + 380.0 * (k * 0.618_033_988_749_894_9).fract(),
        210.0 + 180.0 * (k * 0.414_213_562_373_095_1).fract(),
    ]
}

fn compensate_rust(reps: usize) -> f64 {
    let nominal = Scissor::paper_2015().to_nominal();
    let text = common::map_json(&nominal, &Scissor::paper_2015(), Method::Bicubic, 21, 21);
    let loaded = pkcal_io::map::load_map("probe", &text, &nominal).expect("map");
    let (model, field) = (&loaded.machine, &loaded.field);
    let targets: Vec<[f64; 2]> = (0..TARGETS).map(target).collect();
    let mut sum = 0.0;
    for _ in 0..reps {
        for t in &targets {
            let p = Pose::<2>::from_column_slice(black_box(t));
            let q = model
                .check_pose(&p)
                .ok()
                .and_then(|()| compensate(model, field, &p, Outside::Refuse).ok())
                .filter(|q| model.check_command(q).is_ok());
            sum += black_box(q).map_or(0.0, |q| q.x);
        }
    }
    sum
}

fn compensate_c(reps: usize) -> f64 {
    let nominal = Scissor::paper_2015().to_nominal();
    let text = common::map_json(&nominal, &Scissor::paper_2015(), Method::Bicubic, 21, 21);
    let machine = common::load_machine(&common::machine_text(&nominal)).expect("machine");
    let map = common::load_map(&text, machine).expect("map");
    let targets: Vec<[f64; 2]> = (0..TARGETS).map(target).collect();
    let (mut sum, mut q) = (0.0, [0.0; 2]);
    for _ in 0..reps {
        for t in &targets {
            // SAFETY: live handles; buffers valid for their lengths.
            let s = unsafe { pkcal_compensate(map, machine, black_box(t).as_ptr(), 2, q.as_mut_ptr(), 2, 0) };
            sum += black_box(q)[0] + f64::from(u8::from(s == PkcalStatus::Ok));
        }
    }
    sum
}

/// The ideal commands of `POSES` targets, row after row.
fn commands(real: &Scissor) -> Vec<f64> {
    (0..POSES)
        .flat_map(|k| {
            let q = real.ideal_inverse(&Pose::<2>::from(target(k))).expect("inside");
            [q.x, q.y]
        })
        .collect()
}

fn forward_kernel(reps: usize) -> f64 {
    let real = Scissor::paper_2015();
    let flat = commands(&real);
    let (d1, d2): (Vec<f64>, Vec<f64>) = flat.chunks_exact(2).map(|q| (q[0], q[1])).unzip();
    let (mut x, mut y) = (vec![0.0; POSES], vec![0.0; POSES]);
    for _ in 0..reps {
        let ok = pkcal_core::batch::forward(&real, [black_box(&d1[..]), &d2[..]], [&mut x[..], &mut y[..]]);
        black_box(ok.is_ok());
    }
    x[0] + y[POSES - 1]
}

fn forward_rows(reps: usize) -> f64 {
    let real = Scissor::paper_2015();
    let flat = commands(&real);
    let mut poses = vec![0.0; 2 * POSES];
    for _ in 0..reps {
        for (q, p) in black_box(&flat).chunks_exact(2).zip(poses.chunks_exact_mut(2)) {
            let Ok(v) = real.forward(&pkcal_core::Command::<2>::new(q[0], q[1])) else {
                break;
            };
            p.copy_from_slice(v.as_slice());
        }
        black_box(&mut poses);
    }
    poses[0] + poses[2 * POSES - 1]
}

fn forward_c(reps: usize) -> f64 {
    let real = Scissor::paper_2015();
    let flat = commands(&real);
    let machine = common::load_machine(&common::machine_text(&real)).expect("machine");
    let (mut poses, mut done) = (vec![0.0; 2 * POSES], 0);
    for _ in 0..reps {
        // SAFETY: live handle; buffers valid for their lengths.
        let s = unsafe {
            pkcal_forward_batch(
                machine,
                POSES,
                black_box(flat.as_ptr()),
                flat.len(),
                poses.as_mut_ptr(),
                poses.len(),
                &mut done,
            )
        };
        black_box(s);
    }
    poses[0] + poses[2 * POSES - 1]
}

/// The bench's machines and map, as files in `dir`.
fn write_files(dir: &str) -> std::io::Result<()> {
    let real = Scissor::paper_2015();
    let nominal = real.to_nominal();
    let dir = std::path::Path::new(dir);
    std::fs::write(dir.join("nominal.toml"), common::machine_text(&nominal))?;
    std::fs::write(dir.join("real.toml"), common::machine_text(&real))?;
    let map = common::map_json(&nominal, &real, Method::Bicubic, 21, 21);
    std::fs::write(dir.join("map.json"), map)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if let (Some("write"), Some(dir)) = (args.get(1).map(String::as_str), args.get(2)) {
        if let Err(e) = write_files(dir) {
            eprintln!("probe: cannot write into {dir}: {e}");
            std::process::exit(1);
        }
        return;
    }
    let (Some(mode), Some(Ok(reps))) = (args.get(1), args.get(2).map(|r| r.parse::<usize>())) else {
        eprintln!("usage: probe MODE REPS (see the source for the modes)");
        std::process::exit(2);
    };
    let sum = match mode.as_str() {
        "compensate-rust" => compensate_rust(reps),
        "compensate-c" => compensate_c(reps),
        "forward-kernel" => forward_kernel(reps),
        "forward-rows" => forward_rows(reps),
        "forward-c" => forward_c(reps),
        _ => {
            eprintln!("probe: unknown mode {mode:?}");
            std::process::exit(2);
        }
    };
    println!("{mode} {reps}: checksum {sum}");
}

//! Reference outputs for the Python tests, computed with pkcal's scalar Rust APIs one pose
//! at a time (no code of the binding): `pkcal-py-reference OP MACHINE.toml IN OUT [--check]`.
//!
//! IN holds n×width little-endian f64 (poses x, y for `ideal_inverse`/`inverse`, commands
//! d1, d2 otherwise); OUT receives n rows of the result (2 values, or the 2×2 / 2×13
//! Jacobian row-major), NaN for a row that fails. With `--check` each row is checked as
//! `pkcal ik`/`pkcal fk` check it (the pose or command against the workspace, and the
//! command an inverse kinematics gives).

use std::process::ExitCode;

use pkcal_core::nalgebra::DMatrix;
use pkcal_core::{Command, KinematicsError, Mechanism, Pose, Scissor};

fn read_f64s(path: &str) -> Result<Vec<f64>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    Ok(bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
        .collect())
}

fn inverse_row(m: &Scissor, real: bool, check: bool, x: f64, y: f64) -> Result<Vec<f64>, KinematicsError> {
    let p = Pose::<2>::new(x, y);
    if check {
        m.check_pose(&p)?;
    }
    let q = if real {
        m.inverse(&p)?
    } else {
        m.ideal_inverse(&p)?
    };
    if check {
        m.check_command(&q)?;
    }
    Ok(vec![q.x, q.y])
}

fn row_major(j: &DMatrix<f64>) -> Vec<f64> {
    (0..j.nrows())
        .flat_map(|r| (0..j.ncols()).map(move |c| (r, c)))
        .map(|rc| j[rc])
        .collect()
}

fn command_row(m: &Scissor, op: &str, check: bool, d1: f64, d2: f64) -> Result<Vec<f64>, KinematicsError> {
    let q = Command::<2>::new(d1, d2);
    if check {
        m.check_command(&q)?;
    }
    let dyn_of = |j: pkcal_core::nalgebra::Matrix2<f64>| DMatrix::from_fn(2, 2, |r, c| j[(r, c)]);
    Ok(match op {
        "ideal_forward" => m.ideal_forward(&q)?.as_slice().to_vec(),
        "forward" => m.forward(&q)?.as_slice().to_vec(),
        "ideal_jacobian" => row_major(&dyn_of(m.ideal_jacobian(&q)?)),
        "jacobian" => row_major(&dyn_of(m.jacobian(&q)?)),
        _ => row_major(&m.param_jacobian(&q)?),
    })
}

fn width_of(op: &str) -> Option<usize> {
    match op {
        "ideal_inverse" | "inverse" | "ideal_forward" | "forward" => Some(2),
        "ideal_jacobian" | "jacobian" => Some(4),
        "param_jacobian" => Some(26),
        _ => None,
    }
}

/// `bench-forward MACHINE.toml IN REPEATS`: the median wall time of the batch kernels
/// `par_forward` and `forward` over the commands of IN, printed as JSON (seconds).
fn bench_forward(args: &[String]) -> Result<(), String> {
    let [machine, input, repeats] = args else {
        return Err("usage: pkcal-py-reference bench-forward MACHINE.toml IN REPEATS".into());
    };
    let text = std::fs::read_to_string(machine).map_err(|e| format!("cannot read {machine}: {e}"))?;
    let m = pkcal_io::parse_machine(machine, &text).map_err(|e| e.to_string())?;
    let repeats: usize = repeats
        .parse()
        .map_err(|_| format!("REPEATS {repeats:?}: a whole number"))?;
    let values = read_f64s(input)?;
    let d1: Vec<f64> = values.iter().step_by(2).copied().collect();
    let d2: Vec<f64> = values.iter().skip(1).step_by(2).copied().collect();
    let (mut x, mut y) = (vec![0.0; d1.len()], vec![0.0; d1.len()]);
    let mut median = |parallel: bool| -> Result<f64, String> {
        let mut times = Vec::with_capacity(repeats);
        for _ in 0..repeats + 1 {
            let start = std::time::Instant::now();
            let r = if parallel {
                pkcal_core::batch::par_forward(&m, &d1, &d2, &mut x, &mut y)
            } else {
                pkcal_core::batch::forward(&m, &d1, &d2, &mut x, &mut y)
            };
            times.push(start.elapsed().as_secs_f64());
            r.map_err(|e| e.to_string())?;
        }
        times.remove(0); // the warm-up run
        times.sort_by(f64::total_cmp);
        Ok(times[times.len() / 2])
    };
    let par = median(true)?;
    let seq = median(false)?;
    println!(
        "{{\"poses\": {}, \"par_forward_s\": {par}, \"forward_s\": {seq}, \"threads\": {}}}",
        d1.len(),
        rayon::current_num_threads()
    );
    Ok(())
}

fn run(args: &[String]) -> Result<(), String> {
    if let [first, rest @ ..] = args
        && first == "bench-forward"
    {
        return bench_forward(rest);
    }
    let [op, machine, input, output, rest @ ..] = args else {
        return Err("usage: pkcal-py-reference OP MACHINE.toml IN OUT [--check]".into());
    };
    let check = rest.iter().any(|a| a == "--check");
    let width = width_of(op).ok_or_else(|| format!("unknown op {op}"))?;
    let text = std::fs::read_to_string(machine).map_err(|e| format!("cannot read {machine}: {e}"))?;
    let m = pkcal_io::parse_machine(machine, &text).map_err(|e| e.to_string())?;
    let values = read_f64s(input)?;
    let mut out: Vec<u8> = Vec::with_capacity(values.len() / 2 * width * 8);
    for row in values.chunks_exact(2) {
        let result = match op.as_str() {
            "ideal_inverse" | "inverse" => inverse_row(&m, op == "inverse", check, row[0], row[1]),
            _ => command_row(&m, op, check, row[0], row[1]),
        };
        let row_out = result.unwrap_or_else(|_| vec![f64::NAN; width]);
        for v in row_out {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    std::fs::write(output, out).map_err(|e| format!("cannot write {output}: {e}"))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match run(&args) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}

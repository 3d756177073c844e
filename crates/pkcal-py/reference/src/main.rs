//! Reference outputs for the Python tests, computed with pkcal's scalar Rust APIs one pose
//! at a time (no code of the binding): `pkcal-py-reference OP MACHINE.toml IN OUT [--check]`.
//!
//! MACHINE.toml is a machine file of any registered kind. IN holds n×width little-endian
//! f64 (poses, M per row, for `ideal_inverse`/`inverse`, commands, N per row, otherwise);
//! OUT receives n rows of the result (N or M values, or the M×N / M×P Jacobian
//! row-major), NaN for a row that fails. With `--check` each row is checked as
//! `pkcal ik`/`pkcal fk` check it (the pose or command against the workspace, and the
//! command an inverse kinematics gives; `inverse --check` of a scissor is `pkcal ik
//! --real`: the first of its real inverse solutions within the command limits).

use std::process::ExitCode;

use pkcal_core::nalgebra::{Dim, Matrix, RawStorage, SVector};
use pkcal_core::{AnyMachine, KinematicsError, Mechanism, with_machine};

fn read_f64s(path: &str) -> Result<Vec<f64>, String> {
    let bytes = std::fs::read(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    Ok(bytes
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().unwrap_or([0; 8])))
        .collect())
}

fn read_machine(path: &str) -> Result<AnyMachine, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("cannot read {path}: {e}"))?;
    pkcal_io::machine_file::parse_any_machine(path, &text).map_err(|e| e.to_string())
}

fn inverse_row<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    m: &Mech,
    real: bool,
    check: bool,
    row: &[f64],
) -> Result<Vec<f64>, KinematicsError> {
    let p = SVector::<f64, M>::from_column_slice(row);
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
    Ok(q.as_slice().to_vec())
}

fn row_major<R: Dim, C: Dim, S: RawStorage<f64, R, C>>(j: &Matrix<f64, R, C, S>) -> Vec<f64> {
    (0..j.nrows())
        .flat_map(|r| (0..j.ncols()).map(move |c| (r, c)))
        .map(|rc| j[rc])
        .collect()
}

fn command_row<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    m: &Mech,
    op: &str,
    check: bool,
    row: &[f64],
) -> Result<Vec<f64>, KinematicsError> {
    let q = SVector::<f64, N>::from_column_slice(row);
    if check {
        m.check_command(&q)?;
    }
    Ok(match op {
        "ideal_forward" => m.ideal_forward(&q)?.as_slice().to_vec(),
        "forward" => m.forward(&q)?.as_slice().to_vec(),
        "ideal_jacobian" => row_major(&m.ideal_jacobian(&q)?),
        "jacobian" => row_major(&m.jacobian(&q)?),
        _ => row_major(&m.param_jacobian(&q)?),
    })
}

/// `pkcal ik --real` of the scissor on every pose row: the first of its real inverse
/// solutions (within the command limits), NaN where there is none.
fn scissor_real_rows(m: &pkcal_core::Scissor, values: &[f64]) -> Vec<u8> {
    let mut out = Vec::with_capacity(values.len() * 8);
    for row in values.chunks_exact(2) {
        let found = m.real_inverse_solutions(&SVector::<f64, 2>::from_column_slice(row));
        let q = found.commands.first().map_or([f64::NAN; 2], |q| [q.x, q.y]);
        for v in q {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    out
}

/// The input and output widths of `op` for a mechanism of N commands, M pose coordinates
/// and P error parameters.
fn widths_of(op: &str, n: usize, m: usize, p: usize) -> Option<(usize, usize)> {
    match op {
        "ideal_inverse" | "inverse" => Some((m, n)),
        "ideal_forward" | "forward" => Some((n, m)),
        "ideal_jacobian" | "jacobian" => Some((n, m * n)),
        "param_jacobian" => Some((n, m * p)),
        _ => None,
    }
}

/// Every row of `values` through `op`, little-endian f64, NaN rows for failures.
fn rows_of<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    m: &Mech,
    op: &str,
    check: bool,
    values: &[f64],
) -> Result<Vec<u8>, String> {
    let (width_in, width) =
        widths_of(op, N, M, m.params().len()).ok_or_else(|| format!("unknown op {op}"))?;
    let mut out: Vec<u8> = Vec::with_capacity(values.len() / width_in * width * 8);
    for row in values.chunks_exact(width_in) {
        let result = match op {
            "ideal_inverse" | "inverse" => inverse_row(m, op == "inverse", check, row),
            _ => command_row(m, op, check, row),
        };
        for v in result.unwrap_or_else(|_| vec![f64::NAN; width]) {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
    Ok(out)
}

/// `bench-forward MACHINE.toml IN REPEATS`: the median wall time of the batch kernels
/// `par_forward` and `forward` over the commands of IN (N per row, any kind), printed as JSON
/// (seconds).
fn bench_forward(args: &[String]) -> Result<(), String> {
    let [machine, input, repeats] = args else {
        return Err("usage: pkcal-py-reference bench-forward MACHINE.toml IN REPEATS".into());
    };
    let m = read_machine(machine)?;
    let repeats: usize = repeats
        .parse()
        .map_err(|_| format!("REPEATS {repeats:?}: a whole number"))?;
    let values = read_f64s(input)?;
    let (par, seq, n) = with_machine!(&m, m => time_forward(m, &values, repeats))?;
    println!(
        "{{\"poses\": {n}, \"par_forward_s\": {par}, \"forward_s\": {seq}, \"threads\": {}}}",
        rayon::current_num_threads()
    );
    Ok(())
}

/// The median times of `par_forward` and `forward` over row-major commands, and the count.
fn time_forward<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    m: &Mech,
    values: &[f64],
    repeats: usize,
) -> Result<(f64, f64, usize), String> {
    let n = values.len() / N;
    let columns: Vec<Vec<f64>> = (0..N)
        .map(|j| values.iter().skip(j).step_by(N).copied().collect())
        .collect();
    let inputs: [&[f64]; N] = std::array::from_fn(|j| columns[j].as_slice());
    let mut outputs = vec![vec![0.0; n]; M];
    let mut median = |parallel: bool| -> Result<f64, String> {
        let mut times = Vec::with_capacity(repeats + 1);
        for _ in 0..repeats + 1 {
            let poses: Vec<&mut [f64]> = outputs.iter_mut().map(Vec::as_mut_slice).collect();
            let poses: [&mut [f64]; M] = poses.try_into().map_err(|_| "pose columns".to_string())?;
            let start = std::time::Instant::now();
            let r = if parallel {
                pkcal_core::batch::par_forward(m, inputs, poses)
            } else {
                pkcal_core::batch::forward(m, inputs, poses)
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
    Ok((par, seq, n))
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
    let m = read_machine(machine)?;
    let values = read_f64s(input)?;
    let out = match (&m, op.as_str(), check) {
        (AnyMachine::Scissor(s), "inverse", true) => scissor_real_rows(s, &values),
        _ => with_machine!(&m, m => rows_of(m, op, check, &values))?,
    };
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

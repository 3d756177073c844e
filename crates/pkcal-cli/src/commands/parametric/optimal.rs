//! `plan --optimal`: the D-optimal choice of poses among candidates for the identifiable
//! parameters (greedy forward selection, then a Fedorov exchange), compared with a plain
//! grid of the same size.

use anyhow::{Context, Result, ensure};
use pkcal_calib::identify::{analyze, residual_jacobian};
use pkcal_core::nalgebra::DMatrix;
use pkcal_core::scissor::PARAM_NAMES;
use pkcal_core::{Command, Mechanism, Pose, Scissor};
use pkcal_io::points::{parse_poses, write_poses};
use pkcal_sim::paths::grid;

use crate::cli::PlanArgs;
use crate::commands::read_text;
use crate::output::write_atomic;

/// Observability indices of a Jacobian: O1 = Π σ, O2 = σmin/σmax, O3 = σmin.
type Observability = (f64, f64, f64);

/// log det(JᵀJ) of the rows of the chosen poses (−∞ when singular).
fn log_det(rows: &[DMatrix<f64>], chosen: &[usize], p: usize) -> f64 {
    let mut m = DMatrix::<f64>::zeros(p, p);
    for &k in chosen {
        m += rows[k].transpose() * &rows[k];
    }
    m.cholesky().map_or(f64::NEG_INFINITY, |c| {
        2.0 * c.l().diagonal().iter().map(|d| d.ln()).sum::<f64>()
    })
}

fn stacked(rows: &[DMatrix<f64>], chosen: &[usize]) -> DMatrix<f64> {
    let p = rows[0].ncols();
    let mut j = DMatrix::zeros(2 * chosen.len(), p);
    for (r, &k) in chosen.iter().enumerate() {
        j.view_mut((2 * r, 0), (2, p)).copy_from(&rows[k]);
    }
    j
}

pub fn plan_optimal(args: &PlanArgs, machine: &Scissor) -> Result<()> {
    let n = args.optimal.unwrap_or(0);
    let candidates = read_candidates(args, machine)?;
    ensure!(
        n >= 1 && n <= candidates.len(),
        "--optimal {n}: must be between 1 and the {} candidates",
        candidates.len()
    );
    let commands: Vec<Command<2>> = candidates
        .iter()
        .map(|p| machine.ideal_inverse(p))
        .collect::<Result<_, _>>()?;
    let design = Design::of(machine, &commands)?;
    let p = design.free.len();
    ensure!(
        2 * n >= p,
        "--optimal {n}: {p} identifiable parameters need at least {} poses",
        p.div_ceil(2)
    );
    let chosen = d_optimal(&design.rows, n, p);
    let optimal = observability(&stacked(&design.rows, &chosen));
    let plain = plain_grid(machine, &candidates, n, &design)?;
    let poses: Vec<Pose<2>> = chosen.iter().map(|k| candidates[*k]).collect();
    let text = write_poses(&poses)?;
    match &args.output {
        Some(path) => write_atomic(path, text.as_bytes(), args.force)?,
        None => print!("{text}"),
    }
    errln!(
        "plan --optimal: {n} of {} candidates, D-optimal for the {p} identifiable parameters ({})",
        candidates.len(),
        design.base.join(", ")
    );
    print_observability(n, optimal, plain);
    Ok(())
}

/// The candidate poses of `--from`, each checked against the workspace.
fn read_candidates(args: &PlanArgs, machine: &Scissor) -> Result<Vec<Pose<2>>> {
    let from = args
        .from
        .as_ref()
        .context("--optimal needs --from candidates.csv")?;
    let file = from.display().to_string();
    parse_poses(&file, &read_text(from)?)?
        .iter()
        .map(|p| {
            machine.check_pose(&p.value).with_context(|| {
                format!(
                    "{file}:{}: candidate (x, y) = ({}, {})",
                    p.line, p.value.x, p.value.y
                )
            })?;
            Ok(p.value)
        })
        .collect::<Result<_>>()
}

/// What the choice works on: the base set of all candidates (D-optimality of a singular
/// information matrix is 0 for every choice, so it optimises over what can be
/// identified), the candidates' column norms and each candidate's two scaled rows.
struct Design {
    base: Vec<String>,
    free: Vec<usize>,
    norms: Vec<f64>,
    rows: Vec<DMatrix<f64>>,
}

impl Design {
    fn of(machine: &Scissor, commands: &[Command<2>]) -> Result<Self> {
        let all: Vec<usize> = (0..PARAM_NAMES.len()).collect();
        let (j_all, names) = residual_jacobian(machine, commands, &all, false)?;
        let base = analyze(&j_all, &names).base;
        let free: Vec<usize> = all
            .iter()
            .copied()
            .filter(|i| base.iter().any(|b| b == PARAM_NAMES[*i]))
            .collect();
        let (j, _) = residual_jacobian(machine, commands, &free, false)?;
        let p = free.len();
        let norms: Vec<f64> = (0..p)
            .map(|c| j.column(c).norm().max(f64::MIN_POSITIVE))
            .collect();
        let rows: Vec<DMatrix<f64>> = (0..commands.len())
            .map(|k| DMatrix::from_fn(2, p, |r, c| j[(2 * k + r, c)] / norms[c]))
            .collect();
        Ok(Self {
            base,
            free,
            norms,
            rows,
        })
    }
}

/// `n` of the candidates' `rows` maximising det(JᵀJ), sorted: greedy forward selection
/// with a small ridge (so early, rank-deficient steps compare), then a Fedorov exchange
/// until no swap raises det(JᵀJ) (DETMAX-like).
fn d_optimal(rows: &[DMatrix<f64>], n: usize, p: usize) -> Vec<usize> {
    let mut chosen = greedy(rows, n, p);
    exchange(rows, &mut chosen, p);
    chosen.sort_unstable();
    chosen
}

/// Greedy forward selection of `n` candidates by log det(JᵀJ + 10⁻⁹ I).
fn greedy(rows: &[DMatrix<f64>], n: usize, p: usize) -> Vec<usize> {
    let mut chosen: Vec<usize> = Vec::with_capacity(n);
    let ridge = |set: &[usize]| {
        let mut m = DMatrix::<f64>::identity(p, p) * 1e-9;
        for &k in set {
            m += rows[k].transpose() * &rows[k];
        }
        m.cholesky().map_or(f64::NEG_INFINITY, |c| {
            2.0 * c.l().diagonal().iter().map(|d| d.ln()).sum::<f64>()
        })
    };
    while chosen.len() < n {
        let best = (0..rows.len())
            .filter(|k| !chosen.contains(k))
            .map(|k| {
                let mut trial = chosen.clone();
                trial.push(k);
                (ridge(&trial), k)
            })
            .fold(
                (f64::NEG_INFINITY, usize::MAX),
                |a, b| if b.0 > a.0 { b } else { a },
            );
        chosen.push(best.1);
    }
    chosen
}

/// Fedorov exchange: swaps a chosen candidate for another while that raises det(JᵀJ), at
/// most 20 sweeps.
fn exchange(rows: &[DMatrix<f64>], chosen: &mut [usize], p: usize) {
    let mut current = log_det(rows, chosen, p);
    for _ in 0..20 {
        let mut improved = false;
        for slot in 0..chosen.len() {
            for k in 0..rows.len() {
                if chosen.contains(&k) {
                    continue;
                }
                let old = chosen[slot];
                chosen[slot] = k;
                let d = log_det(rows, chosen, p);
                if d > current + 1e-12 {
                    current = d;
                    improved = true;
                } else {
                    chosen[slot] = old;
                }
            }
        }
        if !improved {
            break;
        }
    }
}

/// Observability with the scaling fixed across plans (the candidates' column norms), so
/// that O1 compares the plans' information, not their own normalisations.
fn observability(j: &DMatrix<f64>) -> Observability {
    let sv = j.singular_values();
    let (max, min) = (sv.max(), sv.min());
    (
        sv.iter().product::<f64>(),
        if max > 0.0 { min / max } else { 0.0 },
        min,
    )
}

/// The observability of the plain grid of `n` poses over the candidates' bounding box.
fn plain_grid(machine: &Scissor, candidates: &[Pose<2>], n: usize, design: &Design) -> Result<Observability> {
    let (x0, x1) = candidates
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, q| {
            (a.0.min(q.x), a.1.max(q.x))
        });
    let (y0, y1) = candidates
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, q| {
            (a.0.min(q.y), a.1.max(q.y))
        });
    let mut side = (n as f64).sqrt().ceil() as usize;
    let grid_poses = loop {
        let g: Vec<Pose<2>> = grid([x0, x1], [y0, y1], side.max(2), side.max(2))
            .into_iter()
            .filter(|q| machine.check_pose(q).is_ok())
            .collect();
        if g.len() >= n || side > 1000 {
            break g;
        }
        side += 1;
    };
    ensure!(
        grid_poses.len() >= n,
        "cannot lay a plain grid of {n} poses in the candidates' region"
    );
    let stride = grid_poses.len() as f64 / n as f64;
    let grid_poses: Vec<Pose<2>> = (0..n).map(|k| grid_poses[(k as f64 * stride) as usize]).collect();
    let grid_commands: Vec<Command<2>> = grid_poses
        .iter()
        .map(|q| machine.ideal_inverse(q))
        .collect::<Result<_, _>>()?;
    let p = design.free.len();
    let (jg, _) = residual_jacobian(machine, &grid_commands, &design.free, false)?;
    let jg = DMatrix::from_fn(jg.nrows(), p, |r, c| jg[(r, c)] / design.norms[c]);
    Ok(observability(&jg))
}

/// The observability table of the optimal plan and the plain grid, on standard error.
fn print_observability(n: usize, optimal: Observability, plain: Observability) {
    errln!(
        "  {:<26}{:>14}{:>14}{:>14}",
        "observability",
        "O1 (Π σ)",
        "O2 (σmin/σmax)",
        "O3 (σmin)"
    );
    errln!(
        "  {:<26}{:>14.4e}{:>14.4e}{:>14.4e}",
        "optimal plan",
        optimal.0,
        optimal.1,
        optimal.2
    );
    errln!(
        "  {:<26}{:>14.4e}{:>14.4e}{:>14.4e}",
        format!("plain grid of {n}"),
        plain.0,
        plain.1,
        plain.2
    );
}

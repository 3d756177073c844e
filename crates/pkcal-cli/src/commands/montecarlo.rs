//! `montecarlo`: tolerance analysis of a batch of machines.

use anyhow::{Context, Result, bail, ensure};
use pkcal_sim::montecarlo::{
    MonteCarloOptions, MonteCarloResult, Percentiles, TargetFailures, Tolerances, run,
};
use serde_json::{Value, json};

use super::read_text;
use crate::cli::MonteCarloArgs;
use crate::output::print_json;

fn pct(p: &Percentiles) -> Value {
    json!({ "count": p.count, "mean": p.mean, "p50": p.p50, "p95": p.p95, "p99": p.p99, "max": p.max })
}

fn target_failures(f: &TargetFailures) -> Value {
    json!({
        "total": f.total(), "machine_not_calibrated": f.machine_not_calibrated,
        "outside_map": f.outside_map, "no_convergence": f.no_convergence, "unreachable": f.unreachable,
    })
}

fn result_json(grid: (usize, usize), r: &MonteCarloResult, spec_um: Option<f64>) -> Value {
    json!({
        "grid": format!("{}x{}", grid.0, grid.1), "machines": r.machines, "calibrated": r.calibrated,
        "failed": r.machine_failures.total(),
        "machine_failures": { "invalid": r.machine_failures.invalid, "unmeasurable": r.machine_failures.unmeasurable },
        "targets": r.targets, "target_failures": target_failures(&r.target_failures),
        "before_um": pct(&r.before), "after_um": pct(&r.after),
        "share_within_spec": spec_um.map(|s| r.share_within(s)),
    })
}

/// One line on what was not counted in the statistics after calibration, by cause.
fn failure_lines(r: &MonteCarloResult) -> [String; 2] {
    let m = &r.machine_failures;
    let f = &r.target_failures;
    [
        format!(
            "{} machines calibrated, {} not ({} with errors the model refuses, {} that cannot reach a measured pose)",
            r.calibrated,
            m.total(),
            m.invalid,
            m.unmeasurable
        ),
        format!(
            "{} targets drawn, {} compensated, {} not ({} on machines not calibrated, {} outside the map, {} did not converge, {} unreachable)",
            r.targets,
            r.after.count,
            f.total(),
            f.machine_not_calibrated,
            f.outside_map,
            f.no_convergence,
            f.unreachable
        ),
    ]
}

pub fn montecarlo(args: &MonteCarloArgs) -> Result<()> {
    if let Some(kind) = &args.kind {
        let info = pkcal_core::find_kind(kind).map_err(|e| anyhow::anyhow!("--kind {kind:?}: {e}"))?;
        if info.name != "scissor-2015" {
            return super::generic::montecarlo::montecarlo(args, info);
        }
    }
    ensure!(
        args.grid.split(['x', 'X', '×']).count() == 2,
        "--grid {:?}: a scissor-2015 grid is NXxNY",
        args.grid
    );
    let path = &args.tolerances;
    let tolerances = pkcal_io::tolerances::parse_tolerances(&path.display().to_string(), &read_text(path)?)?;
    check_counts(args)?;
    let grids = grids_of(args)?;
    let results = run_grids(args, &tolerances, &grids)?;
    if args.json.json {
        print_json_results(args, &results);
        return Ok(());
    }
    println!(
        "pkcal montecarlo: {} machines from {}, {} held-out targets each, instrument σ = {} µm, seed {}",
        args.machines,
        path.display(),
        args.targets,
        args.noise_um,
        args.seed
    );
    if args.sweep_grid.is_some() {
        print_sweep(args, &results);
    } else {
        print_single(args, &results[0]);
    }
    Ok(())
}

/// The machine and target counts, the noise and the spec, checked.
fn check_counts(args: &MonteCarloArgs) -> Result<()> {
    ensure!(
        args.machines >= 1,
        "--machines {}: at least one machine is needed",
        args.machines
    );
    ensure!(
        args.targets >= 1,
        "--targets {}: at least one target is needed",
        args.targets
    );
    ensure!(
        args.noise_um.is_finite() && args.noise_um >= 0.0,
        "--noise-um {}: must be a finite number ≥ 0 (µm)",
        args.noise_um
    );
    if let Some(s) = args.spec_um {
        ensure!(
            s.is_finite() && s > 0.0,
            "--spec-um {s}: must be a finite number > 0 (µm)"
        );
    }
    Ok(())
}

/// The measured grids: `--grid`, or each size of `--sweep-grid` (N×N).
fn grids_of(args: &MonteCarloArgs) -> Result<Vec<(usize, usize)>> {
    Ok(match &args.sweep_grid {
        None => vec![super::parse_grid(&args.grid, 4)?],
        Some(list) => list
            .split(',')
            .map(|n| match n.trim().parse::<usize>() {
                Ok(n) if n >= 4 => Ok((n, n)),
                _ => bail!("--sweep-grid {list:?}: expected sizes of at least 4, e.g. 5,7,11,15,21"),
            })
            .collect::<Result<_>>()?,
    })
}

/// One Monte Carlo batch per grid, on `--threads` workers, with a progress bar each.
fn run_grids(
    args: &MonteCarloArgs,
    tolerances: &Tolerances,
    grids: &[(usize, usize)],
) -> Result<Vec<((usize, usize), MonteCarloResult)>> {
    let path = &args.tolerances;
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = args.threads {
        ensure!(t >= 1, "--threads {t}: at least one thread");
        builder = builder.num_threads(t);
    }
    let pool = builder.build().context("cannot start the worker threads")?;
    let mut results: Vec<((usize, usize), MonteCarloResult)> = Vec::new();
    for g in grids {
        let options = MonteCarloOptions {
            machines: args.machines,
            grid: *g,
            targets: args.targets,
            noise_um: args.noise_um,
            seed: args.seed,
            ..MonteCarloOptions::default()
        };
        let bar = crate::progress::bar(args.machines as u64, &format!("{}×{} grid", g.0, g.1));
        let r = pool.install(|| run(tolerances, &options, &|| bar.inc(1)));
        bar.finish_and_clear();
        let r = r.with_context(|| format!("{}: {}×{} grid", path.display(), g.0, g.1))?;
        results.push((*g, r));
    }
    Ok(results)
}

/// `--json`: one object, or `{ "sweep": [...] }` for a sweep.
fn print_json_results(args: &MonteCarloArgs, results: &[((usize, usize), MonteCarloResult)]) {
    let rows: Vec<Value> = results
        .iter()
        .map(|(g, r)| result_json(*g, r, args.spec_um))
        .collect();
    if args.sweep_grid.is_some() {
        print_json(&json!({ "sweep": rows }));
    } else {
        print_json(&rows[0]);
    }
}

/// The sweep table: one row per grid size.
fn print_sweep(args: &MonteCarloArgs, results: &[((usize, usize), MonteCarloResult)]) {
    println!(
        "  {:<8}{:>10}{:>14}{:>14}{:>12}{:>12}{:>12}",
        "grid", "poses", "after P95", "after max", "within spec", "machines ✗", "targets ✗"
    );
    for ((nx, ny), r) in results {
        let share = args.spec_um.map_or("—".to_owned(), |s| {
            format!("{:.1} %", 100.0 * r.share_within(s))
        });
        println!(
            "  {:<8}{:>10}{:>12.4} µm{:>11.4} µm{:>12}{:>12}{:>12}",
            format!("{nx}×{ny}"),
            nx * ny,
            r.after.p95,
            r.after.max,
            share,
            r.machine_failures.total(),
            r.target_failures.total()
        );
    }
}

/// The result of one grid: the failures, the percentiles before and after, the spec.
fn print_single(args: &MonteCarloArgs, result: &((usize, usize), MonteCarloResult)) {
    let ((nx, ny), r) = result;
    let [machines, targets] = failure_lines(r);
    println!("  measured on a {nx}×{ny} grid; {machines}");
    println!("  {targets}");
    println!(
        "  {:<22}{:>12}{:>12}{:>12}{:>12}",
        "error (µm)", "P50", "P95", "P99", "max"
    );
    for (name, p) in [("before calibration", &r.before), ("after calibration", &r.after)] {
        println!(
            "  {name:<22}{:>12.4}{:>12.4}{:>12.4}{:>12.4}   over {} targets",
            p.p50, p.p95, p.p99, p.max, p.count
        );
    }
    if let Some(s) = args.spec_um {
        println!(
            "  machines within {s} µm after calibration: {:.1} % of all {} (a machine not calibrated, or with a target not compensated, is not within spec)",
            100.0 * r.share_within(s),
            r.machines
        );
    }
}

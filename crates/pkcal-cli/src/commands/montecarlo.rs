//! `montecarlo`: tolerance analysis of a batch of machines.

use anyhow::{Context, Result, bail, ensure};
use pkcal_sim::montecarlo::{MonteCarloOptions, MonteCarloResult, Percentiles, run};
use serde_json::{Value, json};

use super::read_text;
use crate::cli::MonteCarloArgs;
use crate::output::print_json;

fn pct(p: &Percentiles) -> Value {
    json!({ "p50": p.p50, "p95": p.p95, "p99": p.p99, "max": p.max })
}

pub fn montecarlo(args: &MonteCarloArgs) -> Result<()> {
    let path = &args.tolerances;
    let tolerances = pkcal_io::tolerances::parse_tolerances(&path.display().to_string(), &read_text(path)?)?;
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
    let grids: Vec<(usize, usize)> = match &args.sweep_grid {
        None => vec![super::parse_grid(&args.grid, 4)?],
        Some(list) => list
            .split(',')
            .map(|n| match n.trim().parse::<usize>() {
                Ok(n) if n >= 4 => Ok((n, n)),
                _ => bail!("--sweep-grid {list:?}: expected sizes of at least 4, e.g. 5,7,11,15,21"),
            })
            .collect::<Result<_>>()?,
    };
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = args.threads {
        ensure!(t >= 1, "--threads {t}: at least one thread");
        builder = builder.num_threads(t);
    }
    let pool = builder.build().context("cannot start the worker threads")?;
    let mut results: Vec<((usize, usize), MonteCarloResult)> = Vec::new();
    for g in &grids {
        let options = MonteCarloOptions {
            machines: args.machines,
            grid: *g,
            targets: args.targets,
            noise_um: args.noise_um,
            seed: args.seed,
            ..MonteCarloOptions::default()
        };
        let bar = crate::progress::bar(args.machines as u64, &format!("{}×{} grid", g.0, g.1));
        let r = pool.install(|| run(&tolerances, &options, &|| bar.inc(1)));
        bar.finish_and_clear();
        results.push((*g, r));
    }
    if args.json.json {
        let rows: Vec<Value> = results
            .iter()
            .map(|((nx, ny), r)| {
                json!({
                    "grid": format!("{nx}x{ny}"), "machines": r.machines, "failed": r.failed,
                    "before_um": pct(&r.before), "after_um": pct(&r.after),
                    "share_within_spec": args.spec_um.map(|s| r.share_within(s)),
                })
            })
            .collect();
        if args.sweep_grid.is_some() {
            print_json(&json!({ "sweep": rows }));
        } else {
            print_json(&rows[0]);
        }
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
        println!(
            "  {:<8}{:>10}{:>14}{:>14}{:>12}",
            "grid", "poses", "after P95", "after max", "within spec"
        );
        for ((nx, ny), r) in &results {
            let share = args.spec_um.map_or("—".to_owned(), |s| {
                format!("{:.1} %", 100.0 * r.share_within(s))
            });
            println!(
                "  {:<8}{:>10}{:>12.4} µm{:>11.4} µm{:>12}",
                format!("{nx}×{ny}"),
                nx * ny,
                r.after.p95,
                r.after.max,
                share
            );
        }
        return Ok(());
    }
    let ((nx, ny), r) = &results[0];
    println!(
        "  measured on a {nx}×{ny} grid; {} machines calibrated, {} out of reach",
        r.machines, r.failed
    );
    println!(
        "  {:<22}{:>12}{:>12}{:>12}{:>12}",
        "error (µm)", "P50", "P95", "P99", "max"
    );
    for (name, p) in [("before calibration", &r.before), ("after calibration", &r.after)] {
        println!(
            "  {name:<22}{:>12.4}{:>12.4}{:>12.4}{:>12.4}",
            p.p50, p.p95, p.p99, p.max
        );
    }
    if let Some(s) = args.spec_um {
        println!(
            "  machines within {s} µm after calibration: {:.1} %",
            100.0 * r.share_within(s)
        );
    }
    Ok(())
}

//! `montecarlo --kind K` for kinds other than the scissor: machines drawn to tolerances by
//! parameter name, measured on a grid of per-axis counts and calibrated, with percentiles
//! over all machines (failures counted as failures); `--spec-um` gives the share of all
//! machines within spec, `--sweep-grid` one run per grid (the same machines each time).

use anyhow::{Context, Result, bail, ensure};
use pkcal_core::KindInfo;
use pkcal_sim::generic::{
    KindMonteCarlo, KindMonteCarloResult, KindScenario, Layout, MachinePercentiles, MapKind, Method,
    PoseSensor, SweepRow, run_sweep,
};

use crate::cli::MonteCarloArgs;
use crate::commands::read_text;
use crate::commands::simulate::um;
use crate::output::print_json;

/// The method of `--method`, or the kind's default (a bicubic map, or an RBF map when an
/// axis has fewer than the 4 nodes a spline needs; identification beyond 3 pose axes).
fn method_of(text: Option<&str>, info: &KindInfo, counts: &[usize]) -> Result<Method> {
    let spline = counts.iter().all(|c| *c >= 4);
    Ok(match text {
        Some("bicubic") => Method::Map(MapKind::Bicubic),
        Some("rbf") => Method::Map(MapKind::Rbf),
        Some("identify") => Method::Identify,
        Some("hybrid") => Method::Hybrid(if spline { MapKind::Bicubic } else { MapKind::Rbf }),
        Some(other) => bail!("--method {other:?}: expected bicubic, rbf, identify or hybrid"),
        None if info.pose_axes.len() > pkcal_core::field::MAX_DIMENSION => Method::Identify,
        None if spline => Method::Map(MapKind::Bicubic),
        None => Method::Map(MapKind::Rbf),
    })
}

/// The grids of the run: `--grid`, or each of `--sweep-grid` (a bare N is N on every axis,
/// at most 3), checked against the kind's pose axes.
fn grids_of(args: &MonteCarloArgs, info: &KindInfo) -> Result<Vec<Vec<usize>>> {
    let m = info.pose_axes.len();
    let check = |flag: &str, text: &str, counts: Vec<usize>| -> Result<Vec<usize>> {
        ensure!(
            counts.len() <= m,
            "{flag} {text:?}: a {} pose has {m} axes",
            info.name
        );
        Ok(counts)
    };
    let Some(list) = &args.sweep_grid else {
        let counts = crate::cli::parse::grid_counts(&args.grid, 2)
            .map_err(|e| anyhow::anyhow!("--grid {:?}: {e}", args.grid))?;
        return Ok(vec![check("--grid", &args.grid, counts)?]);
    };
    list.split(',')
        .map(|item| {
            let counts = match item.trim().parse::<usize>() {
                Ok(n) => vec![n; m.min(3)],
                Err(_) => crate::cli::parse::grid_counts(item, 2)
                    .map_err(|e| anyhow::anyhow!("--sweep-grid {item:?}: {e}"))?,
            };
            check("--sweep-grid", item, counts)
        })
        .collect()
}

/// `montecarlo` of kind `info`.
///
/// # Errors
/// A tolerance file that cannot be read or parsed, a grid that does not fit the kind, or
/// a scenario the kind refuses.
pub fn montecarlo(args: &MonteCarloArgs, info: &'static KindInfo) -> Result<()> {
    let path = &args.tolerances;
    let file = path.display().to_string();
    let tolerances = pkcal_io::kind_tolerances::parse_kind_tolerances(&file, &read_text(path)?, info)?;
    let grids = grids_of(args, info)?;
    let Some(mut scenario) = KindScenario::default_of(info) else {
        bail!("{}: no default scenario", info.name);
    };
    scenario.machine = tolerances.nominal.clone();
    scenario.sensor = PoseSensor::uniform(info, args.noise_um, args.seed);
    scenario.plan.layout = Layout::Grid(grids[0].clone());
    scenario.method = method_of(args.method.as_deref(), info, &grids[0])?;
    scenario.targets = args.targets;
    scenario.target_seed = args.seed;
    let runs: Vec<(Vec<usize>, Method)> = grids
        .iter()
        .map(|g| Ok((g.clone(), method_of(args.method.as_deref(), info, g)?)))
        .collect::<Result<_>>()?;
    let mc = KindMonteCarlo {
        scenario,
        machines: args.machines,
        seed: args.seed,
    };
    let mut builder = rayon::ThreadPoolBuilder::new();
    if let Some(t) = args.threads {
        ensure!(t >= 1, "--threads {t}: at least one thread");
        builder = builder.num_threads(t);
    }
    let pool = builder.build().context("cannot start the worker threads")?;
    let rows = pool
        .install(|| run_sweep(&tolerances, &mc, &runs))
        .with_context(|| {
            format!(
                "{file}: {} grid",
                args.sweep_grid.as_deref().unwrap_or(&args.grid)
            )
        })?;
    if args.json.json {
        print_json(&json_of(args, &rows)?);
    } else if args.sweep_grid.is_some() {
        print_sweep(args, &rows);
    } else {
        print_table(args, &rows[0].result, &rows[0].grid);
    }
    Ok(())
}

/// The JSON of one run (the result, its grid and the share within spec), or of a sweep
/// (`{"sweep": [...]}`).
fn json_of(args: &MonteCarloArgs, rows: &[SweepRow]) -> Result<serde_json::Value> {
    let one = |row: &SweepRow| -> Result<serde_json::Value> {
        let mut v = serde_json::to_value(&row.result)?;
        v["grid"] = serde_json::json!(row.grid);
        v["poses"] = serde_json::json!(row.poses);
        v["share_within_spec"] = serde_json::json!(args.spec_um.map(|s| row.result.share_within(s)));
        Ok(v)
    };
    if args.sweep_grid.is_none() {
        return one(&rows[0]);
    }
    let sweep: Vec<serde_json::Value> = rows.iter().map(one).collect::<Result<_>>()?;
    Ok(serde_json::json!({ "sweep": sweep }))
}

fn grid_text(counts: &[usize]) -> String {
    let grid: Vec<String> = counts.iter().map(ToString::to_string).collect();
    grid.join("×")
}

fn print_sweep(args: &MonteCarloArgs, rows: &[SweepRow]) {
    outln!(
        "pkcal montecarlo: {} machines of kind {} from {}, {} held-out targets each, instrument σ = {} µm, seed {} (the same machines on every grid)",
        args.machines,
        rows[0].result.kind,
        args.tolerances.display(),
        args.targets,
        args.noise_um,
        args.seed
    );
    outln!(
        "  {:<10}{:>8}  {:<16}{:>14}{:>14}{:>13}{:>10}",
        "grid",
        "poses",
        "method",
        "after P95",
        "after max",
        "within spec",
        "failed"
    );
    for row in rows {
        let r = &row.result;
        let share = args.spec_um.map_or("—".to_owned(), |s| {
            format!("{:.1} %", 100.0 * r.share_within(s))
        });
        outln!(
            "  {:<10}{:>8}  {:<16}{:>14}{:>14}{:>13}{:>10}",
            grid_text(&row.grid),
            row.poses,
            r.method,
            cell(r.after_max_um.p95),
            cell(r.after_max_um.max),
            share,
            r.machines - r.succeeded
        );
    }
    outln!(
        "  after P95 / max: over machines, of each machine's largest held-out position error after calibration (µm); a failed machine counts as ∞ and is out of spec"
    );
}

fn cell(v: Option<f64>) -> String {
    v.map_or_else(|| "failed".to_owned(), um)
}

fn print_table(args: &MonteCarloArgs, r: &KindMonteCarloResult, counts: &[usize]) {
    outln!(
        "pkcal montecarlo: {} machines of kind {} from {}, {} grid, {}, {} held-out targets each, instrument σ = {} µm, seed {}",
        r.machines,
        r.kind,
        args.tolerances.display(),
        grid_text(counts),
        r.method,
        args.targets,
        args.noise_um,
        args.seed
    );
    outln!(
        "  {} calibrated with every target compensated; failed: {} with errors the model refuses, {} not measured or not calibrated, {} with a target not compensated (each counts as ∞ below)",
        r.succeeded,
        r.invalid,
        r.not_calibrated,
        r.target_failures
    );
    outln!(
        "  {:<44}{:>12}{:>12}{:>12}{:>12}",
        "per machine, held-out position error (µm)",
        "P50",
        "P95",
        "P99",
        "max"
    );
    let rows: [(&str, &MachinePercentiles); 3] = [
        ("largest before calibration", &r.before_max_um),
        ("largest after calibration", &r.after_max_um),
        ("rms after calibration", &r.after_rms_um),
    ];
    for (name, p) in rows {
        outln!(
            "  {name:<44}{:>12}{:>12}{:>12}{:>12}",
            cell(p.p50),
            cell(p.p95),
            cell(p.p99),
            cell(p.max)
        );
    }
    if let Some(s) = args.spec_um {
        outln!(
            "  machines within {s} µm after calibration: {:.1} % of all {} (a machine that failed is not within spec)",
            100.0 * r.share_within(s),
            r.machines
        );
    }
}

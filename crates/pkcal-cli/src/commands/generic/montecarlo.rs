//! `montecarlo --kind K` for kinds other than the scissor: machines drawn to tolerances by
//! parameter name, measured on a grid of per-axis counts and calibrated, with percentiles
//! over all machines (failures counted as failures).

use anyhow::{Context, Result, bail, ensure};
use pkcal_core::KindInfo;
use pkcal_sim::generic::{
    KindMonteCarlo, KindMonteCarloResult, KindScenario, Layout, MachinePercentiles, MapKind, Method,
    PoseSensor, run_montecarlo,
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

fn refuse_scissor_only(args: &MonteCarloArgs, kind: &str) -> Result<()> {
    for (given, flag) in [
        (args.sweep_grid.is_some(), "--sweep-grid"),
        (args.spec_um.is_some(), "--spec-um"),
    ] {
        ensure!(
            !given,
            "`pkcal montecarlo {flag}` supports only scissor-2015 machines so far; this run is of {kind}"
        );
    }
    Ok(())
}

/// `montecarlo` of kind `info`.
pub fn montecarlo(args: &MonteCarloArgs, info: &'static KindInfo) -> Result<()> {
    refuse_scissor_only(args, info.name)?;
    let path = &args.tolerances;
    let file = path.display().to_string();
    let tolerances = pkcal_io::kind_tolerances::parse_kind_tolerances(&file, &read_text(path)?, info)?;
    let counts = crate::cli::parse::grid_counts(&args.grid, 2)
        .map_err(|e| anyhow::anyhow!("--grid {:?}: {e}", args.grid))?;
    let m = info.pose_axes.len();
    ensure!(
        counts.len() <= m,
        "--grid {:?}: a {} pose has {m} axes",
        args.grid,
        info.name
    );
    let Some(mut scenario) = KindScenario::default_of(info) else {
        bail!("{}: no default scenario", info.name);
    };
    scenario.machine = tolerances.nominal.clone();
    scenario.sensor = PoseSensor::uniform(info, args.noise_um, args.seed);
    scenario.plan.layout = Layout::Grid(counts.clone());
    scenario.method = method_of(args.method.as_deref(), info, &counts)?;
    scenario.targets = args.targets;
    scenario.target_seed = args.seed;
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
    let r = pool
        .install(|| run_montecarlo(&tolerances, &mc))
        .with_context(|| format!("{file}: {} grid", args.grid))?;
    if args.json.json {
        let mut v = serde_json::to_value(&r)?;
        v["grid"] = serde_json::json!(counts);
        print_json(&v);
    } else {
        print_table(args, &r, &counts);
    }
    Ok(())
}

fn cell(v: Option<f64>) -> String {
    v.map_or_else(|| "failed".to_owned(), um)
}

fn print_table(args: &MonteCarloArgs, r: &KindMonteCarloResult, counts: &[usize]) {
    let grid: Vec<String> = counts.iter().map(ToString::to_string).collect();
    outln!(
        "pkcal montecarlo: {} machines of kind {} from {}, {} grid, {}, {} held-out targets each, instrument σ = {} µm, seed {}",
        r.machines,
        r.kind,
        args.tolerances.display(),
        grid.join("×"),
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
}

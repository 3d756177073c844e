//! `compare`: the uncalibrated machine, the parametric, non-parametric and hybrid
//! calibrations, side by side at held-out targets of a simulated scenario.

use anyhow::{Context, Result, ensure};
use pkcal_sim::Scenario;
use pkcal_sim::compare::{CompareOptions, compare};
use serde_json::{Value, json};

use crate::cli::CompareArgs;
use crate::commands::read_text;
use crate::output::print_json;

/// Stats as JSON.
fn stats_json(s: &pkcal_calib::ComponentStats) -> Value {
    json!({ "mean": s.mean, "rms": s.rms, "p95": s.p95, "max": s.max })
}

pub fn compare_cmd(args: &CompareArgs) -> Result<()> {
    if let Some(s) = crate::commands::simulate::kind_scenario(args.scenario.as_deref())? {
        return crate::commands::generic::simulate::compare(args, s);
    }
    let mut scenario = match &args.scenario {
        None => Scenario::compare_2015(),
        Some(path) => pkcal_io::parse_scenario(&path.display().to_string(), &read_text(path)?)?,
    };
    if let Some(seed) = args.seed {
        scenario.seed = seed;
    }
    let (nx, ny) = crate::commands::parse_grid(&args.grid, 4)?;
    ensure!(
        args.targets >= 1,
        "--targets {}: at least one held-out target is needed",
        args.targets
    );
    let options = CompareOptions {
        grid: (nx, ny),
        targets: args.targets,
        ..CompareOptions::default()
    };
    let c = compare(&scenario, &options).with_context(|| format!("scenario `{}`", scenario.name))?;
    let u = &scenario.unmodelled;
    if args.json.json {
        print_json(&json!({
            "scenario": scenario.name, "measured": c.measured, "targets": c.targets,
            "noise_um": scenario.instrument.noise_um,
            "uncalibrated_um": stats_json(&c.uncalibrated), "parametric_um": stats_json(&c.parametric),
            "nonparametric_um": stats_json(&c.nonparametric), "hybrid_um": stats_json(&c.hybrid),
        }));
        return Ok(());
    }
    println!(
        "pkcal compare: scenario {}, instrument σ = {} µm, sag {} mm, rail waviness {} mm over {} mm, backlash {:?} mm",
        scenario.name,
        scenario.instrument.noise_um,
        u.sag_mm,
        u.straightness_amplitude_mm,
        u.straightness_wavelength_mm,
        u.backlash_mm
    );
    println!(
        "{} poses measured on a {nx}×{ny} grid over [150, 550] × [200, 400] mm; error at {} held-out targets (Euclidean, µm):",
        c.measured, c.targets
    );
    println!(
        "  {:<40}{:>10}{:>10}{:>10}{:>10}",
        "method", "mean", "rms", "P95", "max"
    );
    for (name, s) in [
        ("uncalibrated (ideal inverse kinematics)", &c.uncalibrated),
        ("parametric (identified model)", &c.parametric),
        ("non-parametric (map on the nominal)", &c.nonparametric),
        ("hybrid (map on the identified model)", &c.hybrid),
    ] {
        println!(
            "  {name:<40}{:>10.3}{:>10.3}{:>10.3}{:>10.3}",
            s.mean, s.rms, s.p95, s.max
        );
    }
    Ok(())
}

//! `simulate`, `compare` and `scenario --kind` for scenarios with a `kind`
//! ([`pkcal_sim::generic`]): a table, or with `--json` the same figures as data.

use std::fmt::Write as _;

use anyhow::{Context, Result, bail, ensure};
use pkcal_core::kind::Unit;
use pkcal_sim::generic::{ErrorSummary, Failures, KindResult, KindScenario, SetResult, compare_methods, run};

use crate::cli::{CompareArgs, SimOverrides};
use crate::commands::simulate::um;
use crate::output::print_json;

/// The command line's overrides applied to a scenario with a `kind`.
///
/// # Errors
/// `--iterations` other than 1 (the scissor paper's correction steps; the generic
/// compensation is a Newton solve), or a bad value.
pub fn apply_overrides(s: &mut KindScenario, o: &SimOverrides) -> Result<()> {
    ensure!(
        o.iterations == 1,
        "--iterations {}: correction steps are the scissor paper's method; a {} scenario compensates by a Newton solve (leave --iterations out)",
        o.iterations,
        s.machine.info().name
    );
    if let Some(noise) = o.noise_um {
        ensure!(
            noise.is_finite() && noise >= 0.0,
            "--noise-um {noise}: the noise must be a finite number ≥ 0 (µm)"
        );
        // µm on positions; on angles 1 µm counts as 0.001° (as `measure --noise-um`).
        s.sensor.sigma.iter_mut().for_each(|v| *v = noise * 1e-3);
    }
    if let Some(r) = o.repeats {
        ensure!(r >= 1, "--repeats {r}: at least one reading is needed");
        s.sensor.repeats = r;
    }
    if let Some(seed) = o.seed {
        s.sensor.seed = seed;
    }
    Ok(())
}

/// `simulate` of a scenario with a `kind`.
pub fn simulate(s: &KindScenario, json: bool) -> Result<()> {
    let r = run(s).with_context(|| format!("scenario `{}`", s.name))?;
    if json {
        print_json(&serde_json::to_value(&r)?);
    } else {
        out!("{}", table(&r));
    }
    Ok(())
}

fn sigma_text(s: &KindScenario) -> String {
    let info = s.machine.info();
    let parts: Vec<String> = info
        .pose_axes
        .iter()
        .zip(s.sensor.sigma.iter().zip(&s.sensor.measured))
        .filter(|(_, (_, m))| **m)
        .map(|(a, (v, _))| match a.unit {
            Unit::Millimetre => format!("{} {} µm", a.name, um(v * 1e3)),
            _ => format!("{} {v}°", a.name),
        })
        .collect();
    let unread = s.sensor.measured.iter().filter(|m| !**m).count();
    let note = if unread > 0 {
        format!(" ({unread} axes not measured)")
    } else {
        String::new()
    };
    format!(
        "σ {}{note}, {} reading(s) averaged",
        parts.join(", "),
        s.sensor.repeats
    )
}

fn failures_text(f: &Failures) -> String {
    format!(
        "{} (not calibrated {}, outside the map {}, no convergence {}, unreachable {})",
        f.total(),
        f.not_calibrated,
        f.outside_map,
        f.no_convergence,
        f.unreachable
    )
}

fn unit_label(unit: &str) -> &'static str {
    if unit == "um" { "µm" } else { "°" }
}

fn write_set(out: &mut String, set: &SetResult) {
    let (b, a): (&ErrorSummary, &ErrorSummary) = (&set.before, &set.after);
    // Writing to a String cannot fail.
    let _ = writeln!(
        out,
        "{} ({} poses){:>17}before calibration  |{:>18}after calibration",
        set.name, set.points, "", ""
    );
    let _ = writeln!(
        out,
        "{:<16}{:>12}{:>12}{:>12}  |{:>12}{:>12}{:>12}",
        "axis", "max", "mean", "rms", "max", "mean", "rms"
    );
    // A column of no evaluated pose (every one failed) has no figure: a dash, not 0.
    let cell = |v: f64, s: &ErrorSummary| if s.evaluated == 0 { "—".to_owned() } else { um(v) };
    for (x, y) in b
        .axes
        .iter()
        .chain([&b.position])
        .zip(a.axes.iter().chain([&a.position]))
    {
        let label = format!("{} ({})", x.axis, unit_label(x.unit));
        let _ = writeln!(
            out,
            "{label:<16}{:>12}{:>12}{:>12}  |{:>12}{:>12}{:>12}",
            cell(x.max, b),
            cell(x.mean, b),
            cell(x.rms, b),
            cell(y.max, a),
            cell(y.mean, a),
            cell(y.rms, a)
        );
    }
    let _ = writeln!(
        out,
        "evaluated {} before, {} after; failed before {}, after {}",
        b.evaluated,
        a.evaluated,
        failures_text(&b.failures),
        failures_text(&a.failures)
    );
}

/// The table of a result: a header, then per set (held-out targets, each path) the error
/// per axis and of the position, before and after calibration.
#[must_use]
pub fn table(r: &KindResult) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "pkcal simulate: scenario {}, kind {}, calibration {}",
        r.scenario, r.kind, r.method
    );
    let _ = writeln!(
        out,
        "measured {} poses ({} readings)",
        r.measured_poses, r.readings
    );
    if r.distances > 0 {
        let _ = writeln!(
            out,
            "measured {} distances between effector positions",
            r.distances
        );
    }
    if let Some(why) = &r.calibration_failure {
        let _ = writeln!(
            out,
            "the calibration FAILED: {why}; every pose after it counts as a failure"
        );
    }
    for set in &r.sets {
        let _ = writeln!(out);
        write_set(&mut out, set);
    }
    if let Some(b) = &r.bed {
        write_bed(&mut out, b);
    }
    out
}

/// The warped bed's error (`[bed]`): after the fit, and after the fit + a bed mesh.
fn write_bed(out: &mut String, b: &pkcal_sim::generic::BedResult) {
    let pair = |v: [f64; 2]| format!("{} / {}", um(v[0]), um(v[1]));
    let _ = writeln!(
        out,
        "\nwarped bed ({} points at z = 0): |nozzle z − bed| max / rms µm where z = 0 is commanded",
        b.points
    );
    let _ = writeln!(out, "  after the fit: {}", pair(b.fit));
    if let (Some(i), Some(s)) = (b.interpolated_mesh, b.smoothed_mesh) {
        let _ = writeln!(
            out,
            "  after the fit + the bed mesh (smoothed, pkcal export's default): {}",
            pair(s)
        );
        let _ = writeln!(
            out,
            "  after the fit + the bed mesh (interpolated, --mesh-smoothing none): {}",
            pair(i)
        );
    }
    if let Some(why) = &b.mesh_failure {
        let _ = writeln!(out, "  {why}");
    }
}

/// `compare` of a scenario with a `kind`: every method on the same data.
pub fn compare(args: &CompareArgs, mut s: KindScenario) -> Result<()> {
    s.targets = args.targets;
    if let Some(seed) = args.seed {
        s.sensor.seed = seed;
    }
    let outcomes = compare_methods(&s);
    if args.json.json {
        let rows: Vec<serde_json::Value> = outcomes
            .iter()
            .map(|o| match &o.result {
                Ok(r) => serde_json::json!({"method": o.method.label(), "result": r}),
                Err(e) => serde_json::json!({"method": o.method.label(), "not_applicable": e.to_string()}),
            })
            .collect();
        print_json(&serde_json::json!({"scenario": s.name, "kind": s.machine.info().name, "methods": rows}));
        return Ok(());
    }
    outln!(
        "pkcal compare: scenario {}, kind {}, {}; the same plan, noise and {} held-out targets for every method",
        s.name,
        s.machine.info().name,
        sigma_text(&s),
        s.targets
    );
    outln!(
        "{:<34}{:>14}{:>14}{:>14}{:>10}",
        "method (held-out position, µm)",
        "max",
        "mean",
        "rms",
        "failed"
    );
    for o in &outcomes {
        let label = o.method.label();
        match &o.result {
            Ok(r) => {
                let a = &r.sets[0].after;
                outln!(
                    "{label:<34}{:>14}{:>14}{:>14}{:>10}",
                    um(a.position.max),
                    um(a.position.mean),
                    um(a.position.rms),
                    a.failures.total()
                );
                if let Some(why) = &r.calibration_failure {
                    outln!("  the calibration failed: {why}");
                }
            }
            Err(e) => outln!("{label:<34}  {e}"),
        }
    }
    if let Some(Ok(r)) = outcomes.first().map(|o| &o.result) {
        let b = &r.sets[0].before;
        outln!(
            "{:<34}{:>14}{:>14}{:>14}{:>10}",
            "before calibration (nominal IK)",
            um(b.position.max),
            um(b.position.mean),
            um(b.position.rms),
            b.failures.total()
        );
    }
    Ok(())
}

/// The commented default scenario of kind `kind`.
pub fn scenario_text(kind: &str) -> Result<String> {
    let info = pkcal_core::find_kind(kind).map_err(|e| anyhow::anyhow!("--kind {kind:?}: {e}"))?;
    let Some(s) = KindScenario::default_of(info) else {
        bail!("--kind {kind:?}: no default scenario");
    };
    Ok(pkcal_io::kind_scenario::kind_scenario_to_toml(&s))
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::Kind;
    use pkcal_core::Pose;

    #[test]
    fn a_column_where_every_pose_failed_shows_dashes_not_zeros() {
        // Was: a failed calibration printed an "after" column of 0 µm (the statistics of
        // no pose), which reads as a perfect machine.
        let info = <pkcal_core::LinearDelta as Kind<3, 3>>::INFO;
        let errors = [Pose::<3>::new(0.001, -0.002, 0.003)];
        let failed = Failures::default();
        let set = SetResult {
            name: "held-out".into(),
            points: 1,
            before: ErrorSummary::of(info, &errors, failed),
            after: ErrorSummary::of::<3>(info, &[], failed),
        };
        let mut out = String::new();
        write_set(&mut out, &set);
        let x = out.lines().find(|l| l.starts_with("x (")).expect("the x row");
        let (before, after) = x.split_once('|').expect("two halves");
        assert_eq!(
            before.split_whitespace().skip(2).collect::<Vec<_>>(),
            ["1.0000", "1.0000", "1.0000"],
            "{x}"
        );
        assert_eq!(
            after.split_whitespace().collect::<Vec<_>>(),
            ["—", "—", "—"],
            "{x}"
        );
    }
}

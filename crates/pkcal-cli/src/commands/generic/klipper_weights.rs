//! `pkcal identify --weights klipper`: Klipper's own fit on pkcal's engine, so that a user
//! can check pkcal against the firmware. The free parameters are Klipper's (one delta
//! radius, `radius_a..c` tied; `angle_a`, `angle_b`; `endstop_a..c`; with `--distances`,
//! DELTA_ANALYZE's `arm_a..c`), the weights DELTA_CALIBRATE's and DELTA_ANALYZE's
//! (`pkcal_firmware::parity`): every probe height at σ = 1/√z_weight mm, every distance at
//! 1 mm, z_weight = distances / (0.5 · probe heights) with distances and 1 without. The χ²
//! of the fit is then Klipper's objective, printed beside the fitted values.
//!
//! The workflow: `pkcal import klipper printer.cfg -o DIR/m.toml` writes `DIR/m.toml`,
//! `DIR/m.probes.csv` (the `heightN` records) and `DIR/m.distances.csv`; `pkcal identify
//! --weights klipper --machine DIR/m.toml --measurements DIR/m.probes.csv --distances
//! DIR/m.distances.csv -o fit.toml`. Klipper counts only the probed heights in z_weight;
//! the manual heights (`m.manual-probes.csv`) are not read here.

use anyhow::{Context, Result, bail, ensure};
use pkcal_calib::ident::{Observation, identify as fit};
use pkcal_core::{AnyMachine, Pose};
use pkcal_firmware::{KlipperWeights, klipper_fit_options, klipper_geometry};
use pkcal_io::machine_file::any_machine_to_toml;
use serde_json::json;

use super::identify::{ident_error, input_paths};
use super::observations::{Loaded, load};
use crate::cli::IdentifyArgs;
use crate::output::{ensure_distinct, finite, print_json, write_atomic};

/// Refuses `--weights klipper` on a machine of `kind` (not a linear delta), naming it.
///
/// # Errors
/// When `--weights klipper` was given.
pub fn refuse_kind(args: &IdentifyArgs, kind: &str) -> Result<()> {
    ensure!(
        args.weights != "klipper",
        "`pkcal identify --weights klipper` fits Klipper's delta parameters with its weights: it is for linear-delta machines only; this machine is {kind}"
    );
    Ok(())
}

/// Refuses the options that would change Klipper's fit.
fn refuse_options(args: &IdentifyArgs) -> Result<()> {
    let changed = [
        (args.params.trim() != "all", "--params"),
        (args.fix.is_some(), "--fix"),
        (args.bounds.is_some(), "--bounds"),
        (args.tolerances.is_some(), "--tolerances"),
        (args.frame, "--frame"),
        (args.loss != "l2", "--loss huber"),
        (args.drop_outliers, "--drop-outliers"),
        (args.residuals != "pose", "--residuals ik"),
        (args.analyze.is_some(), "--analyze"),
    ];
    if let Some((_, flag)) = changed.iter().find(|(on, _)| *on) {
        bail!(
            "`pkcal identify --weights klipper` fits exactly Klipper's parameters at Klipper's weights: {flag} would change that fit (drop it, or use --weights sigma)"
        );
    }
    Ok(())
}

/// `identify --weights klipper` on `machine`.
///
/// # Errors
/// A machine other than a linear delta, options that change Klipper's fit, measurements
/// other than probe heights (`a,b,c,z`), fewer measured values than Klipper's parameters,
/// a failed fit; nothing is written then.
pub fn identify(args: &IdentifyArgs, machine: &AnyMachine) -> Result<()> {
    let AnyMachine::LinearDelta(delta) = machine else {
        return refuse_kind(args, machine.info().name);
    };
    refuse_options(args)?;
    let output = args
        .output
        .as_ref()
        .context("-o FILE is needed: where to write the identified machine")?;
    ensure_distinct(output, &input_paths(args))?;
    ensure!(
        args.force || !output.exists(),
        "{} exists already: pass --force to overwrite it; nothing was written",
        output.display()
    );
    let path = args
        .measurements
        .as_deref()
        .context("--weights klipper needs --measurements: the probe heights (a,b,c,z) Klipper fits")?;
    let mut loaded = load(
        delta,
        Some(path),
        args.distances.as_deref(),
        Pose::<3>::repeat(1.0),
        1.0,
    )?;
    ensure!(
        loaded.measured_axes == Some([false, false, true]),
        "{}: Klipper's fit takes probe heights: the columns a,b,c,z (z alone measured)",
        path.display()
    );
    let probes = loaded.observations.len() - loaded.distances;
    let weights = KlipperWeights::of(probes, loaded.distances);
    reweight(&mut loaded, weights);
    let options = klipper_fit_options(loaded.distances > 0);
    let free = if loaded.distances > 0 { 9 } else { 6 };
    ensure!(
        loaded.rows() >= free,
        "{}: {} measured values for Klipper's {free} parameters: fewer points than parameters; nothing was written",
        path.display(),
        loaded.rows()
    );
    let id = fit(delta, &loaded.observations, &options).map_err(|e| ident_error(&loaded, e))?;
    for v in &id.params {
        finite("an identified value", *v)?;
    }
    let geometry = klipper_geometry(&id.machine).context("Klipper's model of the fit")?;
    write_atomic(
        output,
        any_machine_to_toml(&AnyMachine::LinearDelta(id.machine)).as_bytes(),
        args.force,
    )?;
    let summary = Summary {
        probes,
        distances: loaded.distances,
        weights,
        objective: id.chi_square,
        evaluations: id.evaluations,
    };
    if args.json.json {
        print_json(&summary.json(geometry.spec()));
    } else {
        summary.print(geometry.spec(), &output.display().to_string());
    }
    Ok(())
}

/// Every observation at Klipper's σ: probe heights at 1/√z_weight mm, distances at 1 mm.
fn reweight(loaded: &mut Loaded<3, 3>, w: KlipperWeights) {
    for o in &mut loaded.observations {
        match o {
            Observation::Pose { sigma, .. } => *sigma = Pose::<3>::repeat(w.probe_sigma_mm),
            Observation::Distance { sigma, .. } => *sigma = w.distance_sigma_mm,
            Observation::Inverse { .. } => {}
        }
    }
}

/// What the fit found.
struct Summary {
    probes: usize,
    distances: usize,
    weights: KlipperWeights,
    /// Klipper's objective at the fit, mm².
    objective: f64,
    evaluations: usize,
}

impl Summary {
    fn json(&self, g: &pkcal_core::delta::GeometrySpec) -> serde_json::Value {
        json!({
            "weights": "klipper",
            "probes": self.probes,
            "distances": self.distances,
            "z_weight": self.weights.z_weight,
            "objective": self.objective,
            "evaluations": self.evaluations,
            "klipper": {
                "delta_radius": g.delta_radius,
                "angle": g.tower_angle_deg,
                "arm_length": g.arm_length,
                "position_endstop": g.position_endstop,
            },
        })
    }

    fn print(&self, g: &pkcal_core::delta::GeometrySpec, output: &str) {
        let (what, n) = if self.distances > 0 {
            ("DELTA_ANALYZE", 9)
        } else {
            ("DELTA_CALIBRATE", 6)
        };
        outln!(
            "identify --weights klipper: {} probe heights and {} distances, Klipper's {n} parameters at z_weight {:.9} (Levenberg–Marquardt, {} evaluations) -> {output}",
            self.probes,
            self.distances,
            self.weights.z_weight,
            self.evaluations
        );
        outln!(
            "  Klipper's objective ({what}: z_weight·Σ(z − height)² + Σ(distance error)²): {:.9e} mm²",
            self.objective
        );
        outln!("  delta_radius: {:.6}", g.delta_radius);
        for (i, tower) in ["a", "b", "c"].iter().enumerate() {
            outln!(
                "  stepper_{tower}: angle {:.6}, arm_length {:.6}, position_endstop {:.6}",
                g.tower_angle_deg[i],
                g.arm_length[i],
                g.position_endstop[i]
            );
        }
    }
}

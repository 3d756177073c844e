//! What `identify` prints for any kind: the identifiability report, the parameters with
//! their standard errors, the noise the residuals imply, as text or as JSON.

use std::path::Path;

use pkcal_calib::ident::{Combination, Identifiability};
use serde_json::{Value, json};

use super::identify::Outcome;
use crate::cli::IdentifyArgs;
use crate::output::print_json;

/// The `--json` result of an identification.
pub(super) fn print_outcome_json<K, const N: usize, const M: usize>(
    args: &IdentifyArgs,
    o: &Outcome<K, N, M>,
) {
    let (id, locks, factor, sigma) = (&o.id, &o.locks, o.factor, o.sigmas.pose);
    let mut v = report_json(&id.report);
    // What the data cannot support is advice too: what to measure to free it.
    v["advice"] = json!(locks.iter().chain(&id.report.advice).collect::<Vec<_>>());
    v["parameters"] = parameters_json(o.info, &id.params, &id.report);
    v["measured_axes"] = json!(o.axes());
    v["poses"] = json!(o.poses());
    v["distances"] = json!(o.loaded.distances);
    v["sigma"] = json!(sigma);
    v["sigma_deg"] = json!(o.sigmas.angle);
    v["distance_sigma"] = json!(o.sigmas.distance);
    v["locked"] = json!(locks);
    v["residuals"] = json!(args.residuals);
    v["variance_factor"] = json!(factor);
    v["sigma_estimated"] = json!(factor.map(|f| f * sigma));
    v["residual_rms_over_sigma"] = json!(o.residual_rms);
    v["evaluations"] = json!(id.evaluations);
    super::robust::add_json(&mut v, &o.findings);
    print_json(&v);
}

/// The text result of an identification written to `output`.
pub(super) fn print_outcome_text<K, const N: usize, const M: usize>(
    args: &IdentifyArgs,
    o: &Outcome<K, N, M>,
    output: &Path,
) {
    let (id, info, sigma) = (&o.id, o.info, o.sigmas.pose);
    let axes = o.axes();
    let poses = o.poses();
    let dist = if o.loaded.distances == 0 {
        String::new()
    } else {
        format!(
            " and {} distances (σ {} µm)",
            o.loaded.distances,
            o.sigmas.distance * 1e3
        )
    };
    outln!(
        "identify: {poses} measured poses ({} measured, σ {} µm){dist}, Levenberg–Marquardt ({} evaluations) -> {}",
        if axes.is_empty() {
            "none".to_owned()
        } else {
            axes.join(",")
        },
        sigma * 1e3,
        id.evaluations,
        output.display()
    );
    for l in &o.locks {
        outln!("  held: {l}");
    }
    let angles = info
        .pose_axes
        .iter()
        .any(|a| a.unit == pkcal_core::kind::Unit::Degree);
    print_noise(args, o.residual_rms, sigma, o.factor, angles);
    super::robust::print(&o.findings);
    print_parameters(info, &id.params, &id.report);
    print_report(&id.report);
}

pub(super) fn print_noise(
    args: &IdentifyArgs,
    residual_rms: f64,
    sigma: f64,
    factor: Option<f64>,
    angles: bool,
) {
    let ik = args.residuals == "ik";
    let per = if ik {
        "command (IK residuals: the commands the model needs for the measured poses)"
    } else {
        "coordinate"
    };
    let deg = if angles && !ik {
        format!(", {}° per angle", args.sigma_deg)
    } else {
        String::new()
    };
    outln!("  residual rms after: {residual_rms:.6} σ (σ = {sigma} mm per {per}{deg})");
    match factor {
        Some(f) => outln!(
            "  σ estimated from the residuals: {:.6} mm per {}{} (variance factor {f:.4} over every σ given); the standard errors are scaled to it",
            f * sigma,
            per.split(' ').next().unwrap_or(per),
            if angles && !ik {
                format!(", {:.6}° per angle", f * args.sigma_deg)
            } else {
                String::new()
            }
        ),
        None => outln!("  no residual degrees of freedom: the standard errors are for the σ given"),
    }
}

fn combination_json(c: &Combination) -> Value {
    json!({
        "text": c.text,
        "terms": c.terms.iter().map(|(n, v)| (n.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
        "singular_value": c.singular_value,
        "hidden_position_um": c.hidden_position_um,
    })
}

pub(super) fn report_json(r: &Identifiability) -> Value {
    json!({
        "unknowns": r.names,
        "singular_values": r.singular_values,
        "rank": r.rank,
        "base_set": r.base_set,
        "unseen": r.unseen.iter().map(combination_json).collect::<Vec<_>>(),
        "weak": r.weak.iter().map(combination_json).collect::<Vec<_>>(),
        "advice": r.advice,
    })
}

/// The standard error of each parameter of the kind: that of its unknown, `None` for a
/// fixed parameter or one the data do not determine.
fn std_errors(info: &pkcal_core::KindInfo, r: &Identifiability) -> Vec<Option<f64>> {
    info.params
        .iter()
        .map(|p| {
            r.names
                .iter()
                .position(|n| n == p.name)
                .and_then(|j| r.standard_errors[j])
        })
        .collect()
}

pub(super) fn parameters_json(info: &pkcal_core::KindInfo, values: &[f64], r: &Identifiability) -> Value {
    let errors = std_errors(info, r);
    let map: serde_json::Map<String, Value> = info
        .params
        .iter()
        .zip(values.iter().zip(errors))
        .map(|(p, (v, e))| (p.name.to_owned(), json!({"value": v, "std_error": e})))
        .collect();
    Value::Object(map)
}

pub(super) fn print_parameters(info: &pkcal_core::KindInfo, values: &[f64], r: &Identifiability) {
    outln!("  {:<22}{:>20}{:>16}", "parameter", "value", "std error");
    for (p, (v, e)) in info.params.iter().zip(values.iter().zip(std_errors(info, r))) {
        match e {
            Some(e) => outln!("  {:<22}{v:>20.10}{e:>16.3e}", p.name),
            None => outln!("  {:<22}{v:>20.10}{:>16}", p.name, "not determined"),
        }
    }
}

pub(super) fn print_report(r: &Identifiability) {
    outln!(
        "  rank {} of {} unknowns; base set: {}",
        r.rank,
        r.names.len(),
        r.base_set.join(", ")
    );
    let hidden = |c: &Combination| {
        c.hidden_position_um.map_or(String::new(), |h| {
            format!(" (hides up to {h:.3} µm per typical error)")
        })
    };
    if !r.unseen.is_empty() {
        outln!("  combinations the data cannot see (kept at their prior value):");
        for c in &r.unseen {
            outln!("    {}{}", c.text, hidden(c));
        }
    }
    if !r.weak.is_empty() {
        outln!("  combinations seen only weakly (worse than one typical error):");
        for c in &r.weak {
            outln!("    {}{}", c.text, hidden(c));
        }
    }
    for a in &r.advice {
        outln!("  advice: {a}");
    }
}

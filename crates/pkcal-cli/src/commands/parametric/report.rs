//! What `identify` prints: the identified parameters with their standard errors, the
//! identifiability at the estimate, correlations, the frame and the gross errors, as text
//! or as one JSON object.

use std::path::Path;

use pkcal_calib::identify::Identification;
use pkcal_core::Scissor;
use serde_json::{Value, json};

use super::{analysis_json, direction_text, finite_or_null, print_analysis};
use crate::cli::IdentifyArgs;
use crate::output::print_json;

/// The `--json` result of an identification; `outlier_rows`: the file lines of the gross
/// errors.
pub(super) fn print_identify_json(id: &Identification<Scissor>, outlier_rows: &[usize]) {
    let params: serde_json::Map<String, Value> = id
        .names
        .iter()
        .zip(id.values.iter().zip(&id.std_errors))
        // A parameter the data do not determine has no standard error: null.
        .map(|(n, (v, e))| (n.clone(), json!({ "value": v, "std_error": e })))
        .collect();
    let a = &id.analysis;
    let corr: Vec<Vec<f64>> = (0..id.correlation.nrows())
        .map(|r| id.correlation.row(r).iter().copied().collect())
        .collect();
    print_json(&json!({
        "parameters": params,
        "singular_values": a.singular_values,
        "condition_number": finite_or_null(a.condition_number),
        "rank": a.rank,
        "unidentifiable": a.unidentifiable.iter().map(|d| d.iter().map(|(n, c)| (n.clone(), json!(c))).collect::<serde_json::Map<_, _>>()).collect::<Vec<_>>(),
        "weakly_identifiable": a.weak.iter().map(|d| d.iter().map(|(n, c)| (n.clone(), json!(c))).collect::<serde_json::Map<_, _>>()).collect::<Vec<_>>(),
        "analysis_at_start": analysis_json(&id.start_analysis),
        "not_identified": id.fixed_unidentifiable,
        "not_determined": id.undetermined.iter().map(|d| d.iter().map(|(n, c)| (n.clone(), json!(c))).collect::<serde_json::Map<_, _>>()).collect::<Vec<_>>(),
        "correlation": { "parameters": id.names, "matrix": corr },
        "rms_before_um": id.rms_before_um,
        "rms_after_um": id.rms_after_um,
        "outlier_lines": outlier_rows,
        "evaluations": id.evaluations,
    }));
}

/// The text result of an identification from `samples` measured poses.
pub(super) fn print_identify_text(
    args: &IdentifyArgs,
    id: &Identification<Scissor>,
    samples: usize,
    output: &Path,
    frame_path: &Path,
    outlier_rows: &[usize],
) {
    println!(
        "identify: {} measured poses, Levenberg–Marquardt ({} evaluations) -> {}",
        samples,
        id.evaluations,
        output.display()
    );
    println!(
        "  residual rms: {:.4} µm before, {:.6} µm after",
        id.rms_before_um, id.rms_after_um
    );
    print_parameters(id);
    if !id.fixed_unidentifiable.is_empty() {
        println!(
            "  not identified (not separable from the others here; kept at their start values): {}",
            id.fixed_unidentifiable.join(", ")
        );
    }
    print_analysis(&id.analysis, "at the identified machine");
    let strong: Vec<String> = (0..id.names.len())
        .flat_map(|a| ((a + 1)..id.names.len()).map(move |b| (a, b)))
        .filter(|(a, b)| id.correlation[(*a, *b)].abs() > 0.99)
        .map(|(a, b)| format!("{}–{} ({:+.4})", id.names[a], id.names[b], id.correlation[(a, b)]))
        .collect();
    if !strong.is_empty() {
        println!("  strongly correlated (|r| > 0.99): {}", strong.join(", "));
    }
    if args.frame {
        println!(
            "  frame: tx {:.6} mm, ty {:.6} mm, rotation {:.9} rad -> {}",
            id.frame.tx,
            id.frame.ty,
            id.frame.rotation,
            frame_path.display()
        );
    }
    if !outlier_rows.is_empty() {
        println!("  gross errors (more than 5 robust σ) on lines: {outlier_rows:?}");
    }
}

/// The identified parameters with their standard errors; "not determined" for those the
/// data do not determine, and the combinations responsible.
fn print_parameters(id: &Identification<Scissor>) {
    println!("  {:<16}{:>20}{:>16}", "parameter", "value", "std error");
    for (n, (v, e)) in id.names.iter().zip(id.values.iter().zip(&id.std_errors)) {
        match e {
            Some(e) => println!("  {n:<16}{v:>20.10}{e:>16.3e}"),
            None => println!("  {n:<16}{v:>20.10}{:>16}", "not determined"),
        }
    }
    if !id.undetermined.is_empty() {
        println!(
            "  not determined by the data (JᵀJ singular, or the fit not quadratic, along these combinations):"
        );
        for d in &id.undetermined {
            println!("    {}", direction_text(d));
        }
    }
}

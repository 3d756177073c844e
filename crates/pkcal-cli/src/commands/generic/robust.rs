//! Gross errors in `identify` for the kinds other than the scissor: the residual test
//! after the fit (`pkcal_calib::ident::robust`), refused by default, left out with
//! `--drop-outliers`, down-weighted with `--loss huber`, both: left out, then the rest
//! fitted under Huber's loss (as for the scissor). The frame's joint fit (`--frame`) is
//! treated the same way. Lines are named as the files
//! have them (1-based), residuals in the measurement's own units.

use anyhow::{Result, bail};
use pkcal_calib::ident::robust::{Gross, Robust, Treatment, identify_drop_then_huber, identify_robust};
use pkcal_calib::ident::{IdentError, IdentOptions, Identified, Observation};
use pkcal_core::{Kind, KindInfo};
use serde_json::{Value, json};

use super::observations::Loaded;
use crate::cli::IdentifyArgs;

/// What the residual test found and what was done, for the report.
pub struct Findings {
    /// `--loss`: `l2` or `huber`.
    loss: &'static str,
    /// The robust scale, in units of the σ given.
    scale: f64,
    /// Gross errors at the final fit (under Huber: those it down-weighted), described.
    gross: Vec<Described>,
    /// Gross errors left out by `--drop-outliers`, described.
    dropped: Vec<Described>,
    /// `file:line` of observations that alone fix a direction of the fit (not testable).
    untestable: Vec<String>,
}

/// A gross error with its place and its residual in words.
struct Described {
    file: String,
    line: usize,
    at: String,
    residual: String,
    gross: Gross,
}

/// The treatment `--loss` and `--drop-outliers` ask for; both together (as for the
/// scissor): the gross errors left out, then the rest fitted under Huber's loss.
fn treatment(args: &IdentifyArgs) -> (Treatment, bool) {
    match (args.loss.as_str(), args.drop_outliers) {
        ("huber", true) => (Treatment::Drop, true),
        ("huber", false) => (Treatment::Huber, false),
        (_, true) => (Treatment::Drop, false),
        _ => (Treatment::Test, false),
    }
}

/// The fit of `loaded` with its gross errors treated as the flags say; the observations it
/// used come back as a [`Loaded`] (without the dropped ones; reweighted under Huber).
///
/// # Errors
/// Gross errors without a flag (each named by file, line, residual, statistic and
/// threshold), or the identification's own errors.
pub fn fit<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    loaded: Loaded<N, M>,
    options: &IdentOptions,
    args: &IdentifyArgs,
    error: impl Fn(&Loaded<N, M>, IdentError) -> anyhow::Error,
) -> Result<(Identified<K>, Loaded<N, M>, Findings)> {
    let (treatment, then_huber) = treatment(args);
    let robust = if then_huber {
        identify_drop_then_huber(m, &loaded.observations, options)
    } else {
        identify_robust(m, &loaded.observations, options, treatment)
    }
    .map_err(|e| error(&loaded, e))?;
    let describe = |g: &Gross| describe(K::INFO, &loaded, g);
    let findings = Findings {
        loss: if treatment == Treatment::Huber || then_huber {
            "huber"
        } else {
            "l2"
        },
        scale: robust.test.scale,
        gross: robust.test.gross.iter().map(describe).collect(),
        dropped: robust.dropped.iter().map(describe).collect(),
        untestable: robust.test.untestable.iter().map(|i| loaded.at(*i)).collect(),
    };
    if treatment == Treatment::Test && !(findings.dropped.is_empty() && findings.gross.is_empty()) {
        let all: Vec<&Gross> = robust.dropped.iter().chain(&robust.test.gross).collect();
        let found: Vec<Described> = all.into_iter().map(describe).collect();
        bail!(
            "{}; check those readings, pass --drop-outliers to leave them out, or --loss huber to down-weight them; nothing was written",
            gross_list(&found, findings.scale)
        );
    }
    if treatment == Treatment::Drop && !then_huber && !findings.gross.is_empty() {
        bail!(
            "{}; they remain after leaving out {} measurements (at most a fifth are): the data disagree more widely than a few blunders; check the machine file and the σ given; nothing was written",
            gross_list(&findings.gross, findings.scale),
            findings.dropped.len()
        );
    }
    let used = kept(loaded, &robust);
    Ok((robust.identified, used, findings))
}

/// The observations of the final fit with their origins.
fn kept<K, const N: usize, const M: usize>(loaded: Loaded<N, M>, robust: &Robust<K, N, M>) -> Loaded<N, M> {
    let keep: Vec<usize> = (0..loaded.observations.len())
        .filter(|i| robust.weights[*i] > 0.0)
        .collect();
    let distances = keep
        .iter()
        .filter(|i| matches!(loaded.observations[**i], Observation::Distance { .. }))
        .count();
    Loaded {
        observations: robust.observations.clone(),
        origin: keep.iter().map(|i| loaded.origin[*i].clone()).collect(),
        measured_axes: loaded.measured_axes,
        distances,
    }
}

/// "file:line: z residual −1.0012 mm (fit − measured) is 98.1 robust σ …" for each.
fn gross_list(gross: &[Described], scale: f64) -> String {
    let rows: Vec<String> = gross
        .iter()
        .map(|d| {
            format!(
                "{}: {} (fit − measured) is {:.1} robust σ (leave-one-out), above the threshold {:.2}",
                d.at, d.residual, d.gross.statistic, d.gross.threshold
            )
        })
        .collect();
    format!(
        "{} gross error(s) among the measurements (studentized leave-one-out residual test, robust σ = {scale:.3} × the σ given): {}",
        gross.len(),
        rows.join("; ")
    )
}

fn describe<const N: usize, const M: usize>(info: &KindInfo, loaded: &Loaded<N, M>, g: &Gross) -> Described {
    let (file, line) = loaded.origin.get(g.index).cloned().unwrap_or_default();
    let parts: Vec<String> = match &loaded.observations[g.index] {
        Observation::Pose { mask, .. } => info
            .pose_axes
            .iter()
            .zip(mask)
            .filter(|(_, m)| **m)
            .zip(&g.residual)
            .map(|((a, _), r)| format!("{} {r:+.4} {}", a.name, unit(a.unit)))
            .collect(),
        Observation::Inverse { .. } => info
            .command_axes
            .iter()
            .zip(&g.residual)
            .map(|(a, r)| format!("{} {r:+.4} {}", a.name, unit(a.unit)))
            .collect(),
        Observation::Distance { .. } => vec![format!("distance {:+.4} mm", g.residual[0])],
    };
    Described {
        at: format!("{file}:{line}"),
        file,
        line,
        residual: format!("residual {}", parts.join(", ")),
        gross: g.clone(),
    }
}

fn unit(u: pkcal_core::kind::Unit) -> &'static str {
    if u == pkcal_core::kind::Unit::Degree {
        "°"
    } else {
        "mm"
    }
}

fn lines(list: &[Described]) -> Vec<usize> {
    list.iter().map(|d| d.line).collect()
}

fn gross_json(list: &[Described]) -> Value {
    json!(
        list.iter()
            .map(|d| json!({
                "file": d.file,
                "line": d.line,
                "residual": d.gross.residual,
                "statistic": d.gross.statistic,
                "threshold": d.gross.threshold,
            }))
            .collect::<Vec<_>>()
    )
}

/// The findings into the `--json` report: `outlier_lines` (the scissor's key: the lines
/// dropped or down-weighted), `gross_errors`, `dropped_lines`, `loss`, `robust_scale`,
/// `untestable`.
pub fn add_json(v: &mut Value, f: &Findings) {
    let outliers = if f.dropped.is_empty() {
        &f.gross
    } else {
        &f.dropped
    };
    v["outlier_lines"] = json!(lines(outliers));
    v["gross_errors"] = gross_json(outliers);
    v["dropped_lines"] = json!(lines(&f.dropped));
    v["loss"] = json!(f.loss);
    v["robust_scale"] = json!(f.scale);
    v["untestable"] = json!(f.untestable);
}

/// The findings in the text report (and a warning on stderr, as for the scissor).
pub fn print(f: &Findings) {
    if !f.dropped.is_empty() {
        let list = gross_list(&f.dropped, f.scale);
        errln!("warning: left out: {list}");
        outln!("  left out (--drop-outliers), lines: {:?}", lines(&f.dropped));
    }
    if f.loss == "huber" && !f.gross.is_empty() {
        errln!(
            "warning: down-weighted by the Huber loss: {}",
            gross_list(&f.gross, f.scale)
        );
        outln!(
            "  down-weighted by the Huber loss (gross errors), lines: {:?}",
            lines(&f.gross)
        );
    }
    if !f.untestable.is_empty() {
        outln!(
            "  not testable for gross errors (each alone fixes a direction of the fit): {}",
            f.untestable.join(", ")
        );
    }
}

//! Parametric calibration: `identify`, `identify --analyze`, `plan --optimal`, `compare`.
//!
//! The helpers that `identify` and its report share are here (parameter selection, the
//! identifiability analysis as text and JSON, the frame file's name); `identify`, its
//! printed `report`, `optimal` (the D-optimal plan) and `compare` have a file each.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, ensure};
use pkcal_calib::identify::Analysis;
use pkcal_core::scissor::PARAM_NAMES;
use serde_json::{Value, json};

mod compare;
mod identify;
mod optimal;
mod report;

pub use compare::compare_cmd;
pub use identify::identify_cmd;
pub use optimal::plan_optimal;

/// Parameter indices from `--params` and `--fix`.
fn free_params(params: &str, fix: Option<&str>) -> Result<Vec<usize>> {
    let index = |name: &str| {
        PARAM_NAMES.iter().position(|n| *n == name).with_context(|| {
            format!(
                "unknown parameter `{name}`; the parameters are {}",
                PARAM_NAMES.join(", ")
            )
        })
    };
    let mut free: Vec<usize> = if params.trim() == "all" {
        (0..PARAM_NAMES.len()).collect()
    } else {
        params
            .split(',')
            .map(|n| index(n.trim()).with_context(|| format!("--params {params:?}")))
            .collect::<Result<_>>()?
    };
    if let Some(fix) = fix {
        for n in fix.split(',') {
            let k = index(n.trim()).with_context(|| format!("--fix {fix:?}"))?;
            free.retain(|i| *i != k);
        }
    }
    free.sort_unstable();
    free.dedup();
    ensure!(!free.is_empty(), "--params/--fix leave no parameter to identify");
    Ok(free)
}

fn finite_or_null(v: f64) -> Value {
    if v.is_finite() { json!(v) } else { Value::Null }
}

fn analysis_json(a: &Analysis) -> Value {
    json!({
        "parameters": a.names,
        "singular_values": a.singular_values,
        "condition_number": finite_or_null(a.condition_number),
        "rank": a.rank,
        "unidentifiable": a.unidentifiable.iter().map(|d| d.iter().map(|(n, c)| (n.clone(), json!(c))).collect::<serde_json::Map<_, _>>()).collect::<Vec<_>>(),
        "weakly_identifiable": a.weak.iter().map(|d| d.iter().map(|(n, c)| (n.clone(), json!(c))).collect::<serde_json::Map<_, _>>()).collect::<Vec<_>>(),
        "base": a.base,
        "observability": { "o1": a.o1, "o2": a.o2, "o3": a.o3 },
    })
}

fn direction_text(d: &[(String, f64)]) -> String {
    d.iter()
        .map(|(n, c)| format!("{c:+.4}·{n}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn print_analysis(a: &Analysis, what: &str) {
    println!(
        "identifiability {what}: rank {} of {}, condition number {:.4e}",
        a.rank,
        a.names.len(),
        a.condition_number
    );
    println!(
        "  singular values of the column-scaled Jacobian: {}",
        a.singular_values
            .iter()
            .map(|s| format!("{s:.3e}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    if a.unidentifiable.is_empty() {
        println!("  every parameter is identifiable from these poses");
    } else {
        println!(
            "  combinations the poses cannot separate (each leaves every pose unchanged to first order):"
        );
        for d in &a.unidentifiable {
            println!("    {}", direction_text(d));
        }
    }
    if !a.weak.is_empty() {
        println!(
            "  combinations identifiable only weakly (σ < 1e-4 σmax: noise is amplified 10⁴-fold along them):"
        );
        for d in &a.weak {
            println!("    {}", direction_text(d));
        }
    }
    println!(
        "  base (identifiable) set, by QR with column pivoting: {}",
        a.base.join(", ")
    );
}

/// `FILE.frame.toml` beside `FILE.toml`, built from the path's bytes (a lossy `display()`
/// would rename a non-UTF-8 name).
pub(crate) fn frame_file_name(output: &Path) -> PathBuf {
    let mut name = output.with_extension("").into_os_string();
    name.push(".frame.toml");
    PathBuf::from(name)
}

#[cfg(test)]
mod frame_name_tests {
    use super::*;

    #[test]
    fn the_frame_file_keeps_the_outputs_bytes() {
        use std::os::unix::ffi::OsStrExt;
        let odd = Path::new(std::ffi::OsStr::from_bytes(b"dir/id\xff.toml"));
        assert_eq!(
            frame_file_name(odd).as_os_str().as_bytes(),
            b"dir/id\xff.frame.toml"
        );
        assert_eq!(
            frame_file_name(Path::new("a/id.toml")),
            PathBuf::from("a/id.frame.toml")
        );
    }
}

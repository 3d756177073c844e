//! `report` and `plot`: what a person looks at.
//!
//! The figures and sections of a scissor's simulation report are built in `simulation`,
//! those of measured data in `measured`; this file gathers and writes them.

use std::path::Path;

use anyhow::{Context, Result, bail, ensure};
use pkcal_core::Pose;
use pkcal_report::Figure;
use pkcal_report::html::{Block, Report, Section};
use pkcal_report::render::{to_png, to_svg};

use crate::cli::{PlotArgs, ReportArgs, ReportInputs};
use crate::output::{ensure_distinct, write_atomic};

mod measured;
mod simulation;

use measured::measured;
use simulation::simulation;

/// A figure with the key `plot` knows it by and its caption.
pub(crate) struct Named {
    /// `plot`'s name of the figure.
    pub(crate) kind: &'static str,
    /// The path of a path figure.
    pub(crate) path: Option<String>,
    /// The figure.
    pub(crate) figure: Figure,
    /// Its caption in the report.
    pub(crate) caption: String,
}

/// Today's date (UTC) from the system clock, as YYYY-MM-DD (civil-from-days, H. Hinnant).
fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let z = (secs / 86_400) as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

fn meta() -> Vec<(String, String)> {
    vec![
        ("pkcal".into(), env!("CARGO_PKG_VERSION").into()),
        ("date".into(), today()),
        (
            "command line".into(),
            // Arguments that are not UTF-8 are shown with U+FFFD, never a panic.
            std::env::args_os()
                .map(|a| a.to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join(" "),
        ),
    ]
}

/// A value in µm for a table: 4 decimals, or 4 significant digits below 0.01.
pub(crate) fn um(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 0.01 {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
}

pub(super) fn rms(errors: &[(Pose<2>, Pose<2>)]) -> f64 {
    if errors.is_empty() {
        return 0.0;
    }
    (errors.iter().map(|(_, e)| e.norm_squared()).sum::<f64>() / errors.len() as f64).sqrt() * 1e3
}

fn gather(inputs: &ReportInputs) -> Result<(Vec<Named>, Vec<Section>, String)> {
    if let Some(machine) = super::generic::other_kind(inputs.machine.as_deref())? {
        return super::generic::report::gather(inputs, &machine);
    }
    ensure!(
        inputs.real.is_none(),
        "--real: reports of a known real machine are drawn for kinds with a z axis (linear-delta, stewart); for a scissor-2015 the simulation report (--scenario) shows the real machine"
    );
    ensure!(
        inputs.heights.is_none(),
        "--heights: slices are drawn for kinds with a z axis (linear-delta, stewart); a scissor-2015 is planar"
    );
    if inputs.measurements.is_some() {
        let (f, s) = measured(inputs)?;
        Ok((f, s, "pkcal report: measured data".into()))
    } else {
        let (f, s, scenario) = simulation(inputs)?;
        Ok((f, s, format!("pkcal report: simulation {}", scenario.name)))
    }
}

fn inputs_of(inputs: &ReportInputs) -> Vec<&Path> {
    [
        inputs.scenario.as_deref(),
        inputs.machine.as_deref(),
        inputs.measurements.as_deref(),
        inputs.real.as_deref(),
        inputs.map.as_deref(),
        inputs.identified.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect()
}

pub fn report(args: &ReportArgs) -> Result<()> {
    ensure_distinct(&args.output, &inputs_of(&args.inputs))?;
    let (figures, sections, title) = gather(&args.inputs)?;
    let mut all = vec![Section {
        heading: "Figures".into(),
        blocks: figures
            .into_iter()
            .map(|n| Block::Figure(Box::new(n.figure), n.caption))
            .collect(),
    }];
    all.splice(0..0, sections.iter().take(1).cloned());
    all.extend(sections.into_iter().skip(1));
    let html = Report {
        title,
        meta: meta(),
        sections: all,
    }
    .to_html()?;
    write_atomic(&args.output, html.as_bytes(), args.force)?;
    errln!("report: wrote {}", args.output.display());
    Ok(())
}

/// The figure as PNG bytes: drawn in a private temporary folder (the renderer writes to a
/// path), read back, and the folder removed.
fn png_bytes(figure: &Figure, size: (u32, u32)) -> Result<Vec<u8>> {
    let scratch = tempfile::Builder::new()
        .prefix("pkcal-plot-")
        .tempdir()
        .context("cannot create a temporary folder for the PNG")?;
    let file = scratch.path().join("figure.png");
    to_png(figure, size, &file)?;
    std::fs::read(&file).with_context(|| format!("cannot read back {}", file.display()))
}

pub fn plot(args: &PlotArgs) -> Result<()> {
    ensure_distinct(&args.output, &inputs_of(&args.inputs))?;
    let (figures, _, _) = gather(&args.inputs)?;
    let wanted = args.path.clone();
    let fig = figures
        .into_iter()
        .find(|n| n.kind == args.kind && (wanted.is_none() || n.path == wanted))
        .with_context(|| match &wanted {
            Some(p) => format!("there is no {} figure for path `{p}` in these inputs", args.kind),
            None => format!(
                "there is no {} figure for these inputs ({})",
                args.kind,
                super::generic::report::why_missing(&args.kind)
            ),
        })?;
    let ext = args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let size = (1000, 620);
    match ext.as_str() {
        "svg" => write_atomic(&args.output, to_svg(&fig.figure, size)?.as_bytes(), args.force)?,
        "png" => write_atomic(&args.output, &png_bytes(&fig.figure, size)?, args.force)?,
        "" => bail!(
            "{}: the output must end in .svg or .png; it has no extension",
            args.output.display()
        ),
        other => bail!(
            "{}: the output must end in .svg or .png, not .{other}",
            args.output.display()
        ),
    }
    errln!("plot: wrote {}", args.output.display());
    Ok(())
}

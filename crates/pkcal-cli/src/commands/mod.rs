//! One module per command; `run` dispatches.

mod kinematics;
mod montecarlo;
mod parametric;
mod report;
pub mod simulate;
mod workflow;

use std::fs;
use std::path::Path;

use anyhow::{Context, Result};
use pkcal_core::{Geometry, Scissor};

use crate::cli::{Cli, Command, MachineArg};

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Machine => {
            out!("{}", pkcal_io::machine_to_toml(&Scissor::paper_2015()));
            Ok(())
        }
        Command::Ik {
            x,
            y,
            real,
            machine,
            json,
        } => kinematics::ik(&load_machine(&machine)?, x, y, real, json.json),
        Command::Fk {
            d1,
            d2,
            machine,
            json,
        } => kinematics::fk(&load_machine(&machine)?, d1, d2, json.json),
        Command::Workspace {
            grid,
            output,
            force,
            machine,
            json,
        } => kinematics::workspace(
            &load_machine(&machine)?,
            grid,
            output.as_deref(),
            force,
            json.json,
        ),
        Command::Simulate(args) => simulate::simulate(&args),
        Command::Plan(args) => workflow::plan(&args),
        Command::Identify(args) => parametric::identify_cmd(&args),
        Command::Compare(args) => parametric::compare_cmd(&args),
        Command::Report(args) => report::report(&args),
        Command::Plot(args) => report::plot(&args),
        Command::Montecarlo(args) => montecarlo::montecarlo(&args),
        Command::Measure(args) => workflow::measure(&args),
        Command::Calibrate(args) => workflow::calibrate(&args),
        Command::Compensate(args) => workflow::compensate_cmd(&args),
        Command::Scenario => {
            out!(
                "{}",
                pkcal_io::scenario_to_toml(&pkcal_sim::Scenario::paper_2015())
            );
            Ok(())
        }
    }
}

/// Reads a text file, naming it when it cannot be read.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes = fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let text = String::from_utf8(bytes).with_context(|| format!("{} is not UTF-8 text", path.display()))?;
    // A byte-order mark is accepted and ignored.
    Ok(text.strip_prefix('\u{feff}').map(str::to_owned).unwrap_or(text))
}

/// The machine of `--machine`, or the built-in paper-2015 geometry with no errors.
pub fn load_machine(arg: &MachineArg) -> Result<Scissor> {
    match &arg.machine {
        None => Ok(Scissor::nominal(Geometry::paper_2015())),
        Some(path) => {
            let text = read_text(path)?;
            Ok(pkcal_io::parse_machine(&path.display().to_string(), &text)?)
        }
    }
}

/// Gross errors among measurements, as one line naming each by file and line, or `None`.
pub fn outlier_list(
    file: &str,
    measurements: &[pkcal_io::points::Measurement],
    outliers: &[pkcal_calib::maps::Outlier],
) -> Option<String> {
    if outliers.is_empty() {
        return None;
    }
    let rows: Vec<String> = outliers
        .iter()
        .map(|o| {
            format!(
                "{file}:{} ({:.1} µm off)",
                measurements[o.index].line,
                o.residual * 1e3
            )
        })
        .collect();
    Some(format!(
        "{} gross error(s) among the measurements (robust residual test against the other measurements): {}",
        outliers.len(),
        rows.join(", ")
    ))
}

/// `--grid NXxNY` → (NX, NY), each a whole number of at least `min` (a spline needs 4 nodes
/// per axis, a plan of poses 2) and within the bounds of [`crate::cli::parse::grid_dims`].
pub fn parse_grid(text: &str, min: usize) -> Result<(usize, usize)> {
    crate::cli::parse::grid_dims(text, min).map_err(|e| anyhow::anyhow!("--grid {text:?}: {e}"))
}

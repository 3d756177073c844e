//! Options of `report` and `plot`, and the inputs they share (a scenario, measurements
//! or a real machine).

use std::path::PathBuf;

use clap::Args;

use super::SimOverrides;

/// The inputs of a report or a figure.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("data").args(["measurements", "real"])))]
pub struct ReportInputs {
    /// Scenario file for a simulation report (default: the built-in paper-2015).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["measurements", "real"])]
    pub scenario: Option<PathBuf>,
    #[command(flatten)]
    pub sim: SimOverrides,
    /// The nominal machine (the controller's model), for a report of measured data or of a
    /// known real machine; its kind chooses the figures.
    #[arg(long, value_name = "FILE", requires = "data")]
    pub machine: Option<PathBuf>,
    /// Measurement file: a report of measured data (the simulation's options do not apply).
    #[arg(long, value_name = "FILE", conflicts_with_all = ["iterations", "noise_um", "repeats", "seed"])]
    pub measurements: Option<PathBuf>,
    /// The real machine (a machine file of the same kind and geometry, with errors: a
    /// simulation's truth): its error field when driven by the nominal kinematics, on a
    /// dense grid over the slices (kinds with a z axis).
    #[arg(long, value_name = "FILE", requires = "machine", conflicts_with_all = ["iterations", "noise_um", "repeats", "seed"])]
    pub real: Option<PathBuf>,
    /// A compensation map of the machine (from `calibrate`).
    #[arg(long, value_name = "FILE", requires = "data")]
    pub map: Option<PathBuf>,
    /// An identified machine (from `identify`).
    #[arg(long, value_name = "FILE", requires = "data")]
    pub identified: Option<PathBuf>,
    /// Heights of the slices, mm, for kinds with a z axis (default: from the workspace, or
    /// the measured poses' z levels when there are at most six).
    #[arg(
        long,
        value_name = "Z1,Z2,...",
        value_delimiter = ',',
        allow_negative_numbers = true,
        requires = "data"
    )]
    pub heights: Option<Vec<f64>>,
}

/// Options of `report`.
#[derive(Debug, Args)]
pub struct ReportArgs {
    #[command(flatten)]
    pub inputs: ReportInputs,
    /// The HTML file to write.
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: PathBuf,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

/// Options of `plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// The figure. The scissor's: workspace, path-error, error-map-before, error-map-after,
    /// singular-values. Kinds with a z axis (the slice at the first of --heights):
    /// bed-error (z error over the bed, a heat map), xy-error (XY error vectors), z-error,
    /// orientation-error (a hexapod's rotation error, degrees); each with `-after` for the
    /// error left by --map or --identified.
    #[arg(value_parser = [
        "workspace", "path-error", "error-map-before", "error-map-after", "singular-values",
        "bed-error", "bed-error-after", "xy-error", "xy-error-after", "z-error", "z-error-after",
        "orientation-error", "orientation-error-after",
    ])]
    pub kind: String,
    /// The path of `path-error` (default: the first).
    #[arg(long, value_name = "NAME")]
    pub path: Option<String>,
    #[command(flatten)]
    pub inputs: ReportInputs,
    /// The figure file to write: .svg or .png.
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: PathBuf,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

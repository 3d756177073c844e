//! The command line. Counts, sizes and lengths are checked here by the value parsers of
//! [`parse`] (a bad one is a usage error, exit code 2); what needs a file is checked by the
//! commands. Flags that would be ignored in a combination are refused with it.
//!
//! The options of each group of commands are in their own file (`simulation`, `report`,
//! `identify`, `workflow`), re-exported here.

pub mod parse;

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Kinematic calibration of parallel mechanisms.
#[derive(Debug, Parser)]
#[command(name = "pkcal", version, about, long_about = None)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
    /// No progress bars (they are drawn on stderr only when it is a terminal).
    #[arg(long, global = true)]
    pub quiet: bool,
}

/// The machine to use.
#[derive(Debug, Args)]
pub struct MachineArg {
    /// Machine file (TOML); without it the built-in paper-2015 geometry with no errors.
    #[arg(long, value_name = "FILE")]
    pub machine: Option<PathBuf>,
}

/// Output as JSON.
#[derive(Debug, Args)]
pub struct JsonArg {
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

/// A registered kind's description, by name or alias (a usage error otherwise).
fn parse_kind(name: &str) -> Result<&'static pkcal_core::KindInfo, String> {
    pkcal_core::find_kind(name).map_err(|e| e.to_string())
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print a machine file: the built-in paper-2015 machine with its real errors, or with
    /// --kind the documented default machine of a kind (nominal), commented.
    Machine {
        /// The mechanism kind (`pkcal kinds` lists them).
        #[arg(long, value_name = "KIND", value_parser = parse_kind)]
        kind: Option<&'static pkcal_core::KindInfo>,
    },
    /// List the mechanism kinds with their command axes, pose axes and error parameters.
    Kinds {
        #[command(flatten)]
        json: JsonArg,
    },
    /// The command for a target pose, one number per pose axis of the machine's kind (`x y`
    /// for the scissor, `x y z` for the delta, `x y z a b c` for the Stewart platform, angles
    /// in degrees): the ideal model's, or the real machine's with --real.
    Ik {
        /// The target pose, in the kind's pose axes and units (`pkcal kinds` lists them).
        #[arg(required = true, num_args = 1.., value_name = "POSE", allow_negative_numbers = true)]
        pose: Vec<f64>,
        /// Solve the real machine's inverse kinematics (errors from the machine file).
        #[arg(long)]
        real: bool,
        #[command(flatten)]
        machine: MachineArg,
        #[command(flatten)]
        json: JsonArg,
    },
    /// The pose of the machine at a command, one number per command axis of its kind (`d1 d2`
    /// for the scissor, `a b c` for the delta, `l1 … l6` for the Stewart platform).
    Fk {
        /// The command, in the kind's command axes and units (`pkcal kinds` lists them).
        #[arg(required = true, num_args = 1.., value_name = "COMMAND", allow_negative_numbers = true)]
        command: Vec<f64>,
        /// The pose the forward solve starts from, for kinds whose forward kinematics is
        /// iterative (stewart; default: its home pose): X,Y,Z,A,B,C (mm, degrees).
        #[arg(
            long,
            value_name = "X,Y,Z,A,B,C",
            value_delimiter = ',',
            allow_hyphen_values = true
        )]
        guess: Option<Vec<f64>>,
        #[command(flatten)]
        machine: MachineArg,
        #[command(flatten)]
        json: JsonArg,
    },
    /// The workspace: its ranges and size (the scissor's area; the reachable positions and
    /// orientations of the other kinds, estimated on grids), or the admissible points of a
    /// grid.
    Workspace {
        /// Write the admissible points of a grid over the bounding box as CSV: the scissor's
        /// N×N grid points `x,y` (N from 2 to 1000); for the other kinds the centres of N cells
        /// per axis over the position axes (`x,y,z`; with --position the orientation axes
        /// `a,b,c`), N from 2 to 200.
        #[arg(long, value_name = "N", value_parser = parse::grid_side, conflicts_with = "json")]
        grid: Option<usize>,
        /// The orientation A,B,C (degrees) at which the reachable positions are estimated
        /// (kinds with angles; default: the centre of the bounding box).
        #[arg(long, value_name = "A,B,C", value_delimiter = ',', allow_hyphen_values = true)]
        orientation: Option<Vec<f64>>,
        /// The position X,Y,Z (mm) at which the reachable orientations are estimated (kinds
        /// with angles; default: the centre of the bounding box).
        #[arg(
            long,
            value_name = "X,Y,Z",
            value_delimiter = ',',
            allow_hyphen_values = true,
            conflicts_with = "orientation"
        )]
        position: Option<Vec<f64>>,
        /// Cells per axis of the reachable-volume estimates (2 to 200; not the scissor's).
        #[arg(long, value_name = "N", default_value_t = 40)]
        cells: usize,
        /// Output file for --grid (default: standard output; `-` is standard output too).
        #[arg(short = 'o', long, value_name = "FILE", requires = "grid")]
        output: Option<PathBuf>,
        /// Overwrite an existing output file.
        #[arg(long, requires = "output")]
        force: bool,
        #[command(flatten)]
        machine: MachineArg,
        #[command(flatten)]
        json: JsonArg,
    },
    /// Run the paper's simulation (built-in scenario paper-2015 by default) and print a
    /// table like its Table 1.
    Simulate(SimulateArgs),
    /// Print the built-in scenario as a scenario file (`--kind K`: a commented default
    /// scenario of kind K).
    Scenario(ScenarioArgs),
    /// Plan measurement poses: a grid or seeded random poses inside the workspace.
    Plan(PlanArgs),
    /// The virtual instrument: measure poses or commands on a real machine (simulated).
    Measure(MeasureArgs),
    /// Build a compensation map from measurements.
    Calibrate(CalibrateArgs),
    /// Compensate targets or a path with a map: write the commands to run.
    Compensate(CompensateArgs),
    /// Parametric calibration: identify the error parameters from measurements, or analyse
    /// the identifiability of planned poses (--analyze).
    Identify(IdentifyArgs),
    /// Parametric, non-parametric and hybrid calibration side by side on a simulated
    /// machine with noise and unmodelled errors.
    Compare(CompareArgs),
    /// A self-contained HTML report: of a simulation (default), or of measured data.
    Report(ReportArgs),
    /// One figure of the report alone, as SVG or PNG (by the output's extension).
    Plot(PlotArgs),
    /// Monte Carlo tolerance analysis: a batch of machines built to tolerances, before and
    /// after calibration.
    Montecarlo(MonteCarloArgs),
    /// Read a firmware's configuration (`import klipper printer.cfg`) as a machine file and
    /// its stored probe and distance records as CSV.
    Import(crate::commands::firmware::ImportArgs),
    /// Print a delta firmware's settings (`klipper`, `marlin`, `rrf`) for a machine; with
    /// errors, the firmware model's least-squares fit and the error it leaves.
    Export(crate::commands::firmware::ExportArgs),
    /// Pre-compensate G-code for a delta whose firmware computes with a nominal model.
    Gcode(crate::commands::firmware::GcodeArgs),
}

mod identify;
mod report;
mod simulation;
mod workflow;

pub use identify::{DEFAULT_DISTANCE_SIGMA_UM, DEFAULT_SIGMA_DEG, DEFAULT_SIGMA_UM, IdentifyArgs};
pub use report::{PlotArgs, ReportArgs, ReportInputs};
pub use simulation::{CompareArgs, MonteCarloArgs, ScenarioArgs, SimOverrides, SimulateArgs};
pub use workflow::{CalibrateArgs, CompensateArgs, MeasureArgs, PlanArgs};

//! The command line: raw flags, validated by the commands.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Kinematic calibration of parallel mechanisms.
#[derive(Debug, Parser)]
#[command(name = "pkcal", version, about, long_about = None)]
pub struct Cli {
    /// The command to run.
    #[command(subcommand)]
    pub command: Command,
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

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Print the built-in paper-2015 machine, its real errors included, as a machine file.
    Machine,
    /// Slider inputs d1 d2 for a target (ideal model, or the real machine with --real).
    Ik {
        /// Target x, mm.
        #[arg(allow_negative_numbers = true)]
        x: f64,
        /// Target y, mm.
        #[arg(allow_negative_numbers = true)]
        y: f64,
        /// Solve the real machine's inverse kinematics (errors from the machine file).
        #[arg(long)]
        real: bool,
        #[command(flatten)]
        machine: MachineArg,
        #[command(flatten)]
        json: JsonArg,
    },
    /// End-effector position x y of the machine at slider inputs d1 d2.
    Fk {
        /// Input of slider A, mm.
        #[arg(allow_negative_numbers = true)]
        d1: f64,
        /// Input of slider B, mm.
        #[arg(allow_negative_numbers = true)]
        d2: f64,
        #[command(flatten)]
        machine: MachineArg,
        #[command(flatten)]
        json: JsonArg,
    },
    /// The workspace: x and y ranges and area, or the admissible points of a grid.
    Workspace {
        /// Write the admissible points of an N×N grid over the bounding box as CSV `x,y`.
        #[arg(long, value_name = "N")]
        grid: Option<usize>,
        /// Output file for --grid (default: standard output).
        #[arg(short = 'o', long, value_name = "FILE", requires = "grid")]
        output: Option<PathBuf>,
        /// Overwrite an existing output file.
        #[arg(long)]
        force: bool,
        #[command(flatten)]
        machine: MachineArg,
        #[command(flatten)]
        json: JsonArg,
    },
    /// Run the paper's simulation (built-in scenario paper-2015 by default) and print a
    /// table like its Table 1.
    Simulate(SimulateArgs),
    /// Print the built-in scenario as a scenario file.
    Scenario,
}

/// Options of `simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Scenario file (TOML); without it the built-in paper-2015 scenario.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Correction steps per target (1: the paper's method).
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub iterations: usize,
    /// Instrument noise per axis, µm (overrides the scenario's).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub noise_um: Option<f64>,
    /// Readings averaged per measurement (overrides the scenario's).
    #[arg(long, value_name = "R")]
    pub repeats: Option<u32>,
    /// Seed of the instrument's noise (overrides the scenario's).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub json: JsonArg,
}

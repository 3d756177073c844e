//! The command line. Counts, sizes and lengths are checked here by the value parsers of
//! [`parse`] (a bad one is a usage error, exit code 2); what needs a file is checked by the
//! commands. Flags that would be ignored in a combination are refused with it.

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

/// Options of `montecarlo`.
#[derive(Debug, Args)]
pub struct MonteCarloArgs {
    /// Tolerance file (`[tolerances]` with `{ normal = σ }` or `{ uniform = ± }` per parameter).
    #[arg(long, value_name = "FILE")]
    pub tolerances: PathBuf,
    /// Machines to draw (at most 100000).
    #[arg(long, value_name = "N", value_parser = parse::machine_count)]
    pub machines: usize,
    /// The kind of the machines (default: scissor-2015); the tolerance file names that
    /// kind's parameters.
    #[arg(long, value_name = "KIND")]
    pub kind: Option<String>,
    /// Measured grid: NXxNY over [150, 550] × [200, 400] mm for the scissor; counts per
    /// pose axis (`7x7x3` for the delta) inside the workspace for other kinds.
    #[arg(long, default_value = "21x21", value_name = "NXxNY[xNZ]", value_parser = montecarlo_grid, conflicts_with = "sweep_grid")]
    pub grid: String,
    /// Calibration of other kinds: bicubic, rbf, identify or hybrid (default: a bicubic
    /// map, rbf when an axis has fewer than 4 counts, identify beyond 3 pose axes).
    #[arg(long, value_name = "METHOD", requires = "kind")]
    pub method: Option<String>,
    /// Instrument noise per axis, µm (on angles, 1 µm counts as 0.001°).
    #[arg(long, default_value_t = 0.0, value_name = "S", allow_negative_numbers = true, value_parser = parse::noise_um)]
    pub noise_um: f64,
    /// Held-out targets per machine.
    #[arg(long, default_value_t = 200, value_name = "N", value_parser = parse::target_count)]
    pub targets: usize,
    /// Seed of the run.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The accuracy a machine must reach (its largest error after calibration), µm.
    #[arg(long, value_name = "UM", value_parser = parse::positive_um)]
    pub spec_um: Option<f64>,
    /// "How many poses do I need": the after-calibration P95 for each grid size: N (N×N)
    /// for the scissor; per-axis counts (`3x3x2,5x5x3,7x7x3`) or N (N on every axis, at
    /// most 3) for other kinds.
    #[arg(long, value_name = "N,N,...|NXxNYxNZ,...", value_parser = parse::sweep_grid)]
    pub sweep_grid: Option<String>,
    /// Worker threads (default: all cores; at most 1024).
    #[arg(long, value_name = "N", value_parser = parse::thread_count)]
    pub threads: Option<usize>,
    #[command(flatten)]
    pub json: JsonArg,
}

/// `montecarlo --grid`: `NXxNY` (at least 4 each, the scissor's spline) or `NXxNYxNZ`
/// (at least 2 each; other kinds), kept as given.
fn montecarlo_grid(text: &str) -> Result<String, String> {
    if text.split(['x', 'X', '×']).count() == 3 {
        return parse::grid_counts(text, 2).map(|_| text.to_owned());
    }
    parse::spline_grid(text)
}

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

/// `identify --sigma-um` when not given: a tracker's 10 µm per millimetre coordinate.
pub const DEFAULT_SIGMA_UM: f64 = 10.0;
/// `identify --sigma-deg` when not given: a good tracker's 0.002° per angle.
pub const DEFAULT_SIGMA_DEG: f64 = 0.002;
/// `identify --distance-sigma-um` when not given: calipers, 20 µm.
pub const DEFAULT_DISTANCE_SIGMA_UM: f64 = 20.0;

/// Options of `identify`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("input").required(true).multiple(true).args(["measurements", "distances", "analyze"])))]
pub struct IdentifyArgs {
    /// The nominal machine (the starting point; its errors, if any, are the start values).
    #[arg(long, value_name = "FILE")]
    pub machine: Option<PathBuf>,
    /// Measurement file (`d1,d2,x,y[,x_target,y_target]`; another kind: its commands and
    /// any of its pose columns, e.g. a delta's bed probes `a,b,c,z`).
    #[arg(long, value_name = "FILE", conflicts_with = "analyze")]
    pub measurements: Option<PathBuf>,
    /// Distances between two effector positions (not for the scissor): the command
    /// columns with `1` and `2`, then `distance` (mm), e.g. `a1,b1,c1,a2,b2,c2,distance`
    /// for a delta, as `pkcal import klipper` writes them.
    #[arg(long, value_name = "FILE", conflicts_with = "analyze")]
    pub distances: Option<PathBuf>,
    /// σ of each measured coordinate of --measurements, µm (the fit's weights; the
    /// standard errors are then scaled by the residuals' variance factor).
    #[arg(
        long,
        value_name = "UM",
        default_value_t = DEFAULT_SIGMA_UM,
        allow_negative_numbers = true
    )]
    pub sigma_um: f64,
    /// σ of each measured angle coordinate of --measurements, degrees (kinds whose pose has
    /// angles: the Stewart platform's a, b, c; a good tracker: 0.002°). With --sigma-um it
    /// puts millimetres and degrees on one scale in the fit.
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = DEFAULT_SIGMA_DEG,
        allow_negative_numbers = true
    )]
    pub sigma_deg: f64,
    /// σ of each distance of --distances, µm (calipers: 20).
    #[arg(
        long,
        value_name = "UM",
        default_value_t = DEFAULT_DISTANCE_SIGMA_UM,
        allow_negative_numbers = true
    )]
    pub distance_sigma_um: f64,
    /// Analyse planned poses (`x,y`) instead: identifiability before measuring.
    #[arg(long, value_name = "POSES")]
    pub analyze: Option<PathBuf>,
    /// Parameters to identify: `all` or a comma-separated list of names.
    #[arg(long, default_value = "all")]
    pub params: String,
    /// Parameters to keep at their start values (comma-separated names).
    #[arg(long, value_name = "LIST")]
    pub fix: Option<String>,
    /// `l2` (least squares) or `huber` (robust to gross errors).
    #[arg(long, default_value = "l2", value_parser = ["l2", "huber"], conflicts_with = "analyze")]
    pub loss: String,
    /// What the fit compares: `pose` (each measured pose against the model's forward
    /// kinematics of its command) or `ik` (the command the model needs for the measured pose
    /// against the command given, in command units; full poses only; not for the scissor).
    #[arg(long, default_value = "pose", value_parser = ["pose", "ik"], conflicts_with = "analyze")]
    pub residuals: String,
    /// Identify the instrument's frame too, written to FILE.frame.toml: tx, ty, rotation
    /// for the scissor; tx, ty, tz (mm), rx, ry, rz (degrees) for the 3-D kinds (full poses).
    #[arg(long)]
    pub frame: bool,
    /// Leave gross errors out of the fit (found by a robust residual test); without it
    /// they are an error (under `--loss huber` they are reported and down-weighted).
    #[arg(long, conflicts_with = "analyze")]
    pub drop_outliers: bool,
    /// The fit's weights: `sigma` (each measurement by its own σ) or `klipper` (linear
    /// delta only: Klipper's own 6 parameters, or 9 with --distances, at DELTA_CALIBRATE's
    /// and DELTA_ANALYZE's weights; prints Klipper's objective to compare with the firmware).
    #[arg(long, default_value = "sigma", value_parser = ["sigma", "klipper"], conflicts_with = "analyze")]
    pub weights: String,
    /// The identified machine file to write.
    #[arg(short = 'o', long, value_name = "FILE", conflicts_with = "analyze")]
    pub output: Option<PathBuf>,
    /// Overwrite existing output files.
    #[arg(long, requires = "output")]
    pub force: bool,
    #[command(flatten)]
    pub json: JsonArg,
}

/// Options of `compare`.
#[derive(Debug, Args)]
pub struct CompareArgs {
    /// Scenario file (machine, [unmodelled], instrument); default: the built-in
    /// compare-2015 (σ = 5 µm, sag 30 µm, rail waviness 10 µm over 300 mm).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Measured grid NXxNY over [150, 550] × [200, 400] mm.
    #[arg(long, default_value = "21x21", value_name = "NXxNY", value_parser = parse::spline_grid)]
    pub grid: String,
    /// Held-out targets.
    #[arg(long, default_value_t = 200, value_name = "N", value_parser = parse::target_count)]
    pub targets: usize,
    /// Seed of the instrument's noise (overrides the scenario's).
    #[arg(long)]
    pub seed: Option<u64>,
    #[command(flatten)]
    pub json: JsonArg,
}

/// What a simulation overrides in its scenario.
#[derive(Debug, Args)]
pub struct SimOverrides {
    /// Correction steps per target (1: the paper's method).
    #[arg(long, default_value_t = 1, value_name = "N", value_parser = parse::iteration_count)]
    pub iterations: usize,
    /// Instrument noise per axis, µm (overrides the scenario's).
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = parse::noise_um)]
    pub noise_um: Option<f64>,
    /// Readings averaged per measurement (overrides the scenario's).
    #[arg(long, value_name = "R", value_parser = parse::repeat_count)]
    pub repeats: Option<u32>,
    /// Seed of the instrument's noise (overrides the scenario's).
    #[arg(long, value_name = "N")]
    pub seed: Option<u64>,
}

/// Options of `simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Scenario file (TOML); without it the built-in paper-2015 scenario.
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    #[command(flatten)]
    pub sim: SimOverrides,
    #[command(flatten)]
    pub json: JsonArg,
}

/// Options of `scenario`.
#[derive(Debug, Args)]
pub struct ScenarioArgs {
    /// The kind (`linear-delta`, `stewart`, `scissor-2015`); without it, the scissor's
    /// built-in paper-2015 scenario.
    #[arg(long, value_name = "KIND")]
    pub kind: Option<String>,
}

/// Options of `plan`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("layout").required(true).args(["grid", "random", "optimal", "object"])))]
pub struct PlanArgs {
    /// A grid of NX × NY target poses, e.g. `21x21` (at most 1000 per side, 10⁶ in all).
    #[arg(long, value_name = "NXxNY", value_parser = parse::plan_grid)]
    pub grid: Option<String>,
    /// N seeded random target poses (at most 10⁶).
    #[arg(long, value_name = "N", value_parser = parse::pose_count)]
    pub random: Option<usize>,
    /// N poses picked from --from that maximise the D-optimality of the identification.
    #[arg(long, value_name = "N", requires = "from", value_parser = parse::pose_count)]
    pub optimal: Option<usize>,
    /// Candidate poses (`x,y`) for --optimal.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["grid", "random"])]
    pub from: Option<PathBuf>,
    /// A linear delta's printable calibration object: writes FILE (OpenSCAD) and, beside
    /// it, FILE.distances.csv and FILE.heights.csv, the caliper templates for `identify`.
    #[arg(long, value_name = "FILE.scad", conflicts_with_all = ["grid", "random", "optimal", "output"])]
    pub object: Option<PathBuf>,
    /// Seed of `--random`.
    #[arg(long, default_value_t = 1, conflicts_with_all = ["grid", "optimal"])]
    pub seed: u64,
    /// The region X0,X1,Y0,Y1 (mm); default: the workspace's bounding box.
    #[arg(
        long,
        value_name = "X0,X1,Y0,Y1",
        allow_hyphen_values = true,
        conflicts_with = "optimal"
    )]
    pub region: Option<String>,
    /// Keep poses at least this far (mm) inside the workspace boundary.
    #[arg(long, value_name = "MM", default_value_t = 0.0, allow_negative_numbers = true, value_parser = parse::finite_mm, conflicts_with = "optimal")]
    pub margin: f64,
    /// Output file (default: standard output; `-` is standard output too).
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Overwrite an existing output file.
    #[arg(long, requires = "output")]
    pub force: bool,
    #[command(flatten)]
    pub machine: MachineArg,
}

/// Options of `measure`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["poses", "commands"])))]
pub struct MeasureArgs {
    /// The real machine to measure (machine file with its errors).
    #[arg(
        long,
        value_name = "FILE",
        required_unless_present = "scenario",
        conflicts_with = "scenario"
    )]
    pub machine: Option<PathBuf>,
    /// A scenario file instead: its machine and its [unmodelled] errors (and its
    /// instrument, unless --noise-um or --repeats say otherwise).
    #[arg(long, value_name = "FILE")]
    pub scenario: Option<PathBuf>,
    /// Target poses (`x,y`): commands their ideal inverse kinematics.
    #[arg(long, value_name = "FILE")]
    pub poses: Option<PathBuf>,
    /// Commands (`d1,d2[,x,y]`), e.g. the output of `compensate`: the verification step.
    #[arg(long, value_name = "FILE")]
    pub commands: Option<PathBuf>,
    /// Instrument noise per axis, µm (default 0, or the scenario's); on angle axes (the
    /// Stewart platform's a, b, c) the same number in millidegrees.
    #[arg(long, value_name = "S", allow_negative_numbers = true, value_parser = parse::noise_um)]
    pub noise_um: Option<f64>,
    /// Readings per pose, each written as its own row (default 1, or the scenario's).
    #[arg(long, value_name = "R", value_parser = parse::repeat_count)]
    pub repeats: Option<u32>,
    /// Seed of the instrument's noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Measurement file to write (`d1,d2,x,y,x_target,y_target`).
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: Option<PathBuf>,
    /// Overwrite an existing output file.
    #[arg(long, requires = "output")]
    pub force: bool,
    #[command(flatten)]
    pub json: JsonArg,
}

/// Options of `calibrate`.
#[derive(Debug, Args)]
pub struct CalibrateArgs {
    /// The nominal machine (the controller's model).
    #[arg(long, value_name = "FILE")]
    pub machine: Option<PathBuf>,
    /// Measurement file (`d1,d2,x,y[,x_target,y_target]`; the kind's axes, such as
    /// `l1..l6,x,y,z,a,b,c` for a hexapod).
    #[arg(long, value_name = "FILE")]
    pub measurements: PathBuf,
    /// Map file to write (JSON).
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: PathBuf,
    /// `bicubic` (measurements on a grid, at most 3 pose axes) or `scattered` (any layout;
    /// `rbf` is the same: a polyharmonic RBF, the method for a hexapod's 6-D pose).
    #[arg(long, default_value = "bicubic", value_parser = method_parser())]
    pub method: String,
    /// `auto` (generalised cross-validation), `off`, or a value of λ.
    #[arg(long, default_value = "auto")]
    pub smoothing: String,
    /// Hybrid calibration: build the map on the residuals of this identified machine
    /// (from `identify`); the map then belongs to it.
    #[arg(long, value_name = "FILE")]
    pub base: Option<PathBuf>,
    /// The instrument's frame (as `identify --frame` writes: `[frame] tx, ty, rotation` for
    /// the scissor; `kind`, `[frame] tx, ty, tz, rx, ry, rz` for the 3-D kinds):
    /// measurements are brought into the machine's frame first.
    #[arg(long, value_name = "FILE")]
    pub frame: Option<PathBuf>,
    /// Leave gross errors out of the fit (found by a robust residual test); without it
    /// they are an error. On a grid (`bicubic`) a dropped node is filled with what the
    /// other measurements predict there.
    #[arg(long)]
    pub drop_outliers: bool,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub json: JsonArg,
}

/// `bicubic`, `scattered` or `rbf`, the last stored as `scattered` (the same fit).
fn method_parser() -> impl clap::builder::TypedValueParser<Value = String> {
    clap::builder::TypedValueParser::map(
        clap::builder::PossibleValuesParser::new(["bicubic", "scattered", "rbf"]),
        |s| if s == "rbf" { "scattered".to_owned() } else { s },
    )
}

/// Options of `compensate`.
#[derive(Debug, Args)]
#[command(group(clap::ArgGroup::new("input").required(true).args(["targets", "path"])))]
pub struct CompensateArgs {
    /// The nominal machine the map belongs to.
    #[arg(long, value_name = "FILE")]
    pub machine: Option<PathBuf>,
    /// The compensation map (from `calibrate`).
    #[arg(long, value_name = "FILE")]
    pub map: PathBuf,
    /// Targets (`x,y`; the kind's pose axes, such as `x,y,z,a,b,c` for a hexapod).
    #[arg(long, value_name = "FILE")]
    pub targets: Option<PathBuf>,
    /// A path of targets (`x,y`) joined by straight lines, split so that the compensated
    /// motion stays within --tolerance-um of the lines.
    #[arg(long, value_name = "FILE")]
    pub path: Option<PathBuf>,
    /// Largest deviation from the straight path, µm.
    #[arg(long, value_name = "T", default_value_t = 1.0, allow_negative_numbers = true, value_parser = parse::positive_um, conflicts_with = "targets")]
    pub tolerance_um: f64,
    /// A target outside the map's region: `refuse`, `clamp` or `extrapolate`.
    #[arg(long, default_value = "refuse", value_parser = ["refuse", "clamp", "extrapolate"])]
    pub outside: String,
    /// Command file to write (`x,y,d1,d2`).
    #[arg(short = 'o', long, value_name = "FILE")]
    pub output: PathBuf,
    /// Overwrite an existing output file.
    #[arg(long)]
    pub force: bool,
}

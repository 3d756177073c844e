//! Options of the measurement workflow: `plan`, `measure`, `calibrate` and `compensate`.

use std::path::PathBuf;

use clap::Args;

use super::{JsonArg, MachineArg, parse};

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

//! Options of `identify` and the default uncertainties of its observations.

use std::path::PathBuf;

use clap::Args;

use super::JsonArg;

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
    /// Enforced bounds, in each parameter's unit: `NAME=MIN:MAX`, comma-separated (e.g.
    /// `arm_a=-0.5:0.5,scale_b=-0.005:0.005`). Not for the scissor.
    #[arg(long, value_name = "LIST", allow_hyphen_values = true)]
    pub bounds: Option<String>,
    /// A prior σ per parameter from a tolerance file (as `montecarlo --tolerances`:
    /// `[tolerances]` with `NAME = { normal = σ }` or `{ uniform = h }`, σ = h/√3): a
    /// regularised fit that moves each listed parameter only as far as the data and its
    /// prior agree; a tolerance of 0 holds it. Unlisted parameters get no prior. Not for
    /// the scissor.
    #[arg(long, value_name = "FILE")]
    pub tolerances: Option<PathBuf>,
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

//! Options of the simulation commands: `simulate`, `scenario`, `compare` and `montecarlo`.

use std::path::PathBuf;

use clap::Args;

use super::{JsonArg, parse};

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

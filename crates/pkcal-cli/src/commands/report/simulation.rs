//! The simulation report of a scissor scenario: the workspace and paths, the error along
//! each path before and after correction, the error maps, the identifiability of the
//! nominal machine, and the paper's Table 1 beside pkcal's figures.

use anyhow::{Context, Result};
use pkcal_calib::identify::{Analysis, analyze, residual_jacobian};
use pkcal_calib::{IterationOptions, iterate};
use pkcal_core::{Command, KinematicsError, Mechanism, Pose};
use pkcal_report::build::{error_map_figure, path_error_figure, singular_values_figure, workspace_figure};
use pkcal_report::html::{Block, Section};
use pkcal_sim::paths::grid;
use pkcal_sim::{PAPER_TABLE_1, PhysicalMachine, Scenario, SimulationResult, VirtualInstrument};

use super::{Named, um};
use crate::cli::ReportInputs;

/// The figures and sections of a simulation report.
pub(super) fn simulation(inputs: &ReportInputs) -> Result<(Vec<Named>, Vec<Section>, Scenario)> {
    let scenario = crate::commands::simulate::load_scenario(inputs.scenario.as_deref(), &inputs.sim)?;
    let result = pkcal_sim::simulate(&scenario, inputs.sim.iterations)
        .with_context(|| format!("scenario `{}`", scenario.name))?;
    let mut figures = path_figures(&scenario, &result);
    figures.extend(error_maps(&scenario, inputs.sim.iterations, result.iterations));
    let analysis = nominal_analysis(&scenario)?;
    figures.push(Named {
        kind: "singular-values",
        path: None,
        figure: singular_values_figure(&analysis),
        caption: "Identifiability of the 13 error parameters from a 21×21 grid over [150, 550] × [200, 400] mm, at the nominal machine.".into(),
    });
    let sections = vec![
        Section {
            heading: "Position error of the end effector, µm (the paper's Table 1)".into(),
            blocks: vec![
                Block::Text(format!(
                    "Scenario {}: {} correction step(s); instrument σ = {} µm per axis, {} reading(s) averaged. The error is the path's own component, as in the paper.",
                    scenario.name,
                    result.iterations,
                    scenario.instrument.noise_um,
                    scenario.instrument.repeats
                )),
                table_1(&scenario, &result),
            ],
        },
        Section {
            heading: "Identifiability".into(),
            blocks: vec![Block::List(directions(&analysis))],
        },
        Section {
            heading: "Inputs".into(),
            blocks: vec![
                Block::Text("The scenario, as a file that --scenario reads:".into()),
                Block::Pre(pkcal_io::scenario_to_toml(&scenario)),
            ],
        },
    ];
    Ok((figures, sections, scenario))
}

/// The workspace with the planned paths, and the error along each path.
fn path_figures(scenario: &Scenario, result: &SimulationResult) -> Vec<Named> {
    let g = *scenario.machine.geometry();
    let noise = scenario.instrument.noise_um;
    let mut figures = Vec::new();
    let paths: Vec<(String, Vec<Pose<2>>)> = result
        .paths
        .iter()
        .map(|p| (p.name.clone(), p.targets.clone()))
        .collect();
    let measured: Vec<Pose<2>> = paths.iter().flat_map(|(_, t)| t.iter().copied()).collect();
    figures.push(Named {
        kind: "workspace",
        path: None,
        figure: workspace_figure(&g, &measured, &paths),
        caption: "The workspace (its limits from the stroke, the smallest gap and the smallest link angle) and the planned paths, as in the paper's Fig. 3; every path point is measured.".into(),
    });
    for p in &result.paths {
        figures.push(Named {
            kind: "path-error",
            path: Some(p.name.clone()),
            figure: path_error_figure(p, noise),
            caption: format!(
                "Error of the {} component along path {}, before (ideal inverse kinematics) and after {} correction step(s), as in the paper's Figs. 5–6.",
                p.axis.name(),
                p.name,
                result.iterations
            ),
        });
    }
    figures
}

/// The error of the real machine over the workspace before calibration, and after the
/// paper's compensation (`steps` correction steps, `iterations` as reported) at each pose.
fn error_maps(scenario: &Scenario, steps: usize, iterations: usize) -> Vec<Named> {
    let real = scenario.machine;
    let g = *real.geometry();
    let mut figures = Vec::new();
    let mut physical = PhysicalMachine::new(real, scenario.unmodelled);
    figures.push(Named {
        kind: "error-map-before",
        path: None,
        figure: error_map_figure("Error of the real machine before calibration", &g, 30, |p| {
            let q = real.ideal_inverse(p).ok()?;
            Some(physical.move_to(&q).ok()? - p)
        }),
        caption: "|error| over the workspace at the ideal commands, and the error vectors.".into(),
    });
    let nominal = real.to_nominal();
    let mut instrument = VirtualInstrument::new(scenario.instrument, scenario.seed);
    let mut physical = PhysicalMachine::new(real, scenario.unmodelled);
    let options = IterationOptions {
        steps,
        tolerance: None,
    };
    figures.push(Named {
        kind: "error-map-after",
        path: None,
        figure: error_map_figure("Error after the paper's compensation at each pose", &g, 30, |p| {
            let it = iterate(&nominal, p, |q: &Command<2>| -> Result<Pose<2>, KinematicsError> { Ok(instrument.measure(&physical.move_to(q)?)) }, options).ok()?;
            Some(physical.move_to(&it.command()).ok()? - p)
        }),
        caption: format!("|error| after {iterations} correction step(s) at each grid pose (each pose measured and corrected on its own)."),
    });
    figures
}

/// The identifiability of the 13 parameters from a 21×21 grid, at the nominal machine.
fn nominal_analysis(scenario: &Scenario) -> Result<Analysis> {
    let nominal = scenario.machine.to_nominal();
    let plan: Vec<Command<2>> = grid([150.0, 550.0], [200.0, 400.0], 21, 21)
        .iter()
        .filter_map(|p| nominal.ideal_inverse(p).ok())
        .collect();
    let (j, names) = residual_jacobian(&nominal, &plan, &(0..13).collect::<Vec<_>>(), false)?;
    Ok(analyze(&j, &names))
}

/// pkcal's error per path beside the paper's Table 1 (for the paper-2015 scenario).
fn table_1(scenario: &Scenario, result: &SimulationResult) -> Block {
    let mut rows = Vec::new();
    for p in &result.paths {
        let (b, a) = match p.axis {
            pkcal_sim::Axis::X => (&p.before_um.x, &p.after_um.x),
            pkcal_sim::Axis::Y => (&p.before_um.y, &p.after_um.y),
        };
        rows.push(vec![
            format!("{} ({}), pkcal", p.name, p.axis.name()),
            um(b.max),
            um(b.min),
            um(b.mean),
            um(a.max),
            um(a.min),
            um(a.mean),
            um(a.max.max(p.after_um.norm.max)),
        ]);
        if scenario.name == "paper-2015"
            && let Some(row) = PAPER_TABLE_1.iter().find(|r| r.path == p.name)
        {
            rows.push(vec![
                format!("{} ({}), paper", p.name, p.axis.name()),
                um(row.before[0]),
                um(row.before[1]),
                um(row.before[2]),
                um(row.after[0]),
                um(row.after[1]),
                um(row.after[2]),
                "—".into(),
            ]);
        }
    }
    Block::Table(
        [
            "path",
            "before max",
            "before min",
            "before mean",
            "after max",
            "after min",
            "after mean",
            "after max (Euclidean)",
        ]
        .map(String::from)
        .to_vec(),
        rows,
    )
}

/// The combinations the grid cannot separate, and the base set.
fn directions(analysis: &Analysis) -> Vec<String> {
    let mut directions: Vec<String> = analysis
        .unidentifiable
        .iter()
        .map(|d| {
            format!(
                "not separable: {}",
                d.iter()
                    .map(|(n, c)| format!("{c:+.4}·{n}"))
                    .collect::<Vec<_>>()
                    .join(" ")
            )
        })
        .collect();
    directions.push(format!(
        "base set (QR with column pivoting): {}",
        analysis.base.join(", ")
    ));
    directions
}

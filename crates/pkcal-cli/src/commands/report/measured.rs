//! The report of measured scissor data: the measured poses, the error before calibration,
//! and with a map or an identified machine the residual each leaves, with the
//! identifiability of the parameters from the measured poses.

use std::path::Path;

use anyhow::{Context, Result, ensure};
use pkcal_calib::identify::{analyze, residual_jacobian};
use pkcal_core::{Command, ErrorField, KinematicsError, Mechanism, Pose, Scissor};
use pkcal_io::map::load_map;
use pkcal_io::points::{Measurement, parse_measurements};
use pkcal_report::build::{
    error_map_figure, scattered_error_figure, singular_values_figure, workspace_figure,
};
use pkcal_report::html::{Block, Section};

use super::{Named, rms, um};
use crate::cli::{MachineArg, ReportInputs};
use crate::commands::{load_machine, read_text};

/// A row of the residuals table: what, and its rms in µm.
type StatRow = Vec<String>;

/// The figures and sections of a report of measured data.
pub(super) fn measured(inputs: &ReportInputs) -> Result<(Vec<Named>, Vec<Section>)> {
    let machine = load_machine(
        &MachineArg {
            machine: inputs.machine.clone(),
        },
        "report",
    )?;
    let path = inputs.measurements.as_ref().context("--measurements is needed")?;
    let file = path.display().to_string();
    let ms = parse_measurements(&file, &read_text(path)?)?;
    let g = *machine.geometry();
    let nominal_poses: Vec<Pose<2>> = ms
        .iter()
        .map(|m| machine.ideal_forward(&m.command))
        .collect::<Result<_, _>>()?;
    let before: Vec<(Pose<2>, Pose<2>)> = nominal_poses
        .iter()
        .zip(&ms)
        .map(|(u, m)| (*u, m.measured - u))
        .collect();
    let mut figures = vec![
        Named {
            kind: "workspace",
            path: None,
            figure: workspace_figure(&g, &nominal_poses, &[]),
            caption: format!("The workspace and the {} measured poses of {file}.", ms.len()),
        },
        Named {
            kind: "error-map-before",
            path: None,
            figure: scattered_error_figure("Measured error before calibration", &g, &before),
            caption: "|measured − ideal forward kinematics of the command| at each measured pose.".into(),
        },
    ];
    let mut stats = vec![vec!["before: measured − nominal".to_string(), um(rms(&before))]];
    let mut blocks = Vec::new();
    if let Some(map_path) = &inputs.map {
        let (more, row) = map_figures(&machine, map_path, &ms, &nominal_poses)?;
        stats.push(row);
        figures.extend(more);
    }
    if let Some(id_path) = &inputs.identified {
        let (more, row, id_blocks) = identified_figures(&machine, id_path, &ms, &nominal_poses)?;
        stats.push(row);
        figures.extend(more);
        blocks = id_blocks;
    }
    Ok((figures, sections(stats, blocks, &file, ms.len(), &machine)))
}

/// `--map`: the residual the map leaves at the measured poses (figure and table row), and
/// the map's field over its region.
fn map_figures(
    machine: &Scissor,
    map_path: &Path,
    ms: &[Measurement],
    nominal_poses: &[Pose<2>],
) -> Result<(Vec<Named>, StatRow)> {
    let g = *machine.geometry();
    let loaded = load_map(&map_path.display().to_string(), &read_text(map_path)?, machine)?;
    let field = &loaded.field;
    let residual: Vec<(Pose<2>, Pose<2>)> = ms
        .iter()
        .zip(nominal_poses)
        .map(|(m, u)| {
            Ok((
                *u,
                m.measured - loaded.machine.forward(&m.command)? - field.error(u),
            ))
        })
        .collect::<Result<_, KinematicsError>>()?;
    let row = vec!["after the map: measured − predicted".into(), um(rms(&residual))];
    let figures = vec![
        Named {
            kind: "error-map-after",
            path: None,
            figure: scattered_error_figure("Residual after the compensation map", &g, &residual),
            caption: format!(
                "|measured − map prediction| at each measured pose ({}).",
                map_path.display()
            ),
        },
        Named {
            kind: "error-map-before",
            path: Some("map".into()),
            figure: error_map_figure("The compensation map: |e| over its region", &g, 30, |p| {
                field.contains(p).then(|| field.error(p))
            }),
            caption: "The forward error field of the map over the region it interpolates, with its vectors."
                .into(),
        },
    ];
    Ok((figures, row))
}

/// `--identified`: the residual of the identified machine (figure and table row), the
/// identifiability at it, and the blocks of the identification section.
fn identified_figures(
    machine: &Scissor,
    id_path: &Path,
    ms: &[Measurement],
    nominal_poses: &[Pose<2>],
) -> Result<(Vec<Named>, StatRow, Vec<Block>)> {
    let g = *machine.geometry();
    let id = load_machine(
        &MachineArg {
            machine: Some(id_path.to_path_buf()),
        },
        "report",
    )?;
    ensure!(
        id.geometry() == machine.geometry(),
        "--identified {}: its geometry differs from the machine's",
        id_path.display()
    );
    let residual: Vec<(Pose<2>, Pose<2>)> = ms
        .iter()
        .zip(nominal_poses)
        .map(|(m, u)| Ok((*u, m.measured - id.forward(&m.command)?)))
        .collect::<Result<_, KinematicsError>>()?;
    let row = vec![
        "identified model: measured − predicted".into(),
        um(rms(&residual)),
    ];
    let mut figures = vec![Named {
        kind: "error-map-after",
        path: Some("identified".into()),
        figure: scattered_error_figure("Residual of the identified model", &g, &residual),
        caption: format!(
            "|measured − identified model| at each measured pose ({}).",
            id_path.display()
        ),
    }];
    let commands: Vec<Command<2>> = ms.iter().map(|m| m.command).collect();
    let (j, names) = residual_jacobian(&id, &commands, &(0..13).collect::<Vec<_>>(), false)?;
    let a = analyze(&j, &names);
    figures.push(Named {
        kind: "singular-values",
        path: None,
        figure: singular_values_figure(&a),
        caption: "Identifiability of the 13 parameters from the measured poses, at the identified machine."
            .into(),
    });
    let mut items: Vec<String> = a
        .unidentifiable
        .iter()
        .chain(&a.weak)
        .map(|d| {
            d.iter()
                .map(|(n, c)| format!("{c:+.4}·{n}"))
                .collect::<Vec<_>>()
                .join(" ")
        })
        .collect();
    if items.is_empty() {
        items.push("every parameter is identifiable from these poses".into());
    }
    let blocks = vec![
        Block::Text("Combinations not (or only weakly) separable from these poses:".into()),
        Block::List(items),
        Block::Pre(pkcal_io::machine_to_toml(&id)),
    ];
    Ok((figures, row, blocks))
}

/// The residuals table, the identification (when there is one) and the inputs.
fn sections(
    stats: Vec<StatRow>,
    blocks: Vec<Block>,
    file: &str,
    poses: usize,
    machine: &Scissor,
) -> Vec<Section> {
    let mut sections = vec![Section {
        heading: "Residuals, µm rms (Euclidean)".into(),
        blocks: vec![Block::Table(vec!["what".into(), "rms (µm)".into()], stats)],
    }];
    if !blocks.is_empty() {
        sections.push(Section {
            heading: "Identification".into(),
            blocks,
        });
    }
    sections.push(Section {
        heading: "Inputs".into(),
        blocks: vec![
            Block::Text(format!("Measurements: {file} ({poses} poses). Machine:")),
            Block::Pre(pkcal_io::machine_to_toml(machine)),
        ],
    });
    sections
}

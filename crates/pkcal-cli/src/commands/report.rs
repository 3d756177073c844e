//! `report` and `plot`: what a person looks at.

use std::path::Path;

use anyhow::{Context, Result, bail, ensure};
use pkcal_calib::identify::{analyze, residual_jacobian};
use pkcal_calib::{IterationOptions, iterate};
use pkcal_core::{Command, ErrorField, KinematicsError, Mechanism, Pose};
use pkcal_io::map::load_map;
use pkcal_io::points::parse_measurements;
use pkcal_report::Figure;
use pkcal_report::build::{
    error_map_figure, path_error_figure, scattered_error_figure, singular_values_figure, workspace_figure,
};
use pkcal_report::html::{Block, Report, Section};
use pkcal_report::render::{to_png, to_svg};
use pkcal_sim::paths::grid;
use pkcal_sim::{PAPER_TABLE_1, PhysicalMachine, Scenario, VirtualInstrument};

use super::{load_machine, read_text};
use crate::cli::{MachineArg, PlotArgs, ReportArgs, ReportInputs};
use crate::output::{ensure_distinct, write_atomic};

/// A figure with the key `plot` knows it by and its caption.
pub(crate) struct Named {
    /// `plot`'s name of the figure.
    pub(crate) kind: &'static str,
    /// The path of a path figure.
    pub(crate) path: Option<String>,
    /// The figure.
    pub(crate) figure: Figure,
    /// Its caption in the report.
    pub(crate) caption: String,
}

/// Today's date (UTC) from the system clock, as YYYY-MM-DD (civil-from-days, H. Hinnant).
fn today() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let z = (secs / 86_400) as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!("{y:04}-{m:02}-{d:02}")
}

fn meta() -> Vec<(String, String)> {
    vec![
        ("pkcal".into(), env!("CARGO_PKG_VERSION").into()),
        ("date".into(), today()),
        (
            "command line".into(),
            // Arguments that are not UTF-8 are shown with U+FFFD, never a panic.
            std::env::args_os()
                .map(|a| a.to_string_lossy().into_owned())
                .collect::<Vec<_>>()
                .join(" "),
        ),
    ]
}

/// A value in µm for a table: 4 decimals, or 4 significant digits below 0.01.
pub(crate) fn um(v: f64) -> String {
    if v == 0.0 {
        "0".into()
    } else if v.abs() >= 0.01 {
        format!("{v:.4}")
    } else {
        format!("{v:.3e}")
    }
}

/// The figures and sections of a simulation report.
fn simulation(inputs: &ReportInputs) -> Result<(Vec<Named>, Vec<Section>, Scenario)> {
    let scenario = super::simulate::load_scenario(inputs.scenario.as_deref(), &inputs.sim)?;
    let result = pkcal_sim::simulate(&scenario, inputs.sim.iterations)
        .with_context(|| format!("scenario `{}`", scenario.name))?;
    let real = scenario.machine;
    let g = *real.geometry();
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
        steps: inputs.sim.iterations,
        tolerance: None,
    };
    figures.push(Named {
        kind: "error-map-after",
        path: None,
        figure: error_map_figure("Error after the paper's compensation at each pose", &g, 30, |p| {
            let it = iterate(&nominal, p, |q: &Command<2>| -> Result<Pose<2>, KinematicsError> { Ok(instrument.measure(&physical.move_to(q)?)) }, options).ok()?;
            Some(physical.move_to(&it.command()).ok()? - p)
        }),
        caption: format!("|error| after {} correction step(s) at each grid pose (each pose measured and corrected on its own).", result.iterations),
    });
    let plan: Vec<Command<2>> = grid([150.0, 550.0], [200.0, 400.0], 21, 21)
        .iter()
        .filter_map(|p| nominal.ideal_inverse(p).ok())
        .collect();
    let (j, names) = residual_jacobian(&nominal, &plan, &(0..13).collect::<Vec<_>>(), false)?;
    let analysis = analyze(&j, &names);
    figures.push(Named {
        kind: "singular-values",
        path: None,
        figure: singular_values_figure(&analysis),
        caption: "Identifiability of the 13 error parameters from a 21×21 grid over [150, 550] × [200, 400] mm, at the nominal machine.".into(),
    });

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
    let table = Block::Table(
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
    );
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
    let sections = vec![
        Section {
            heading: "Position error of the end effector, µm (the paper's Table 1)".into(),
            blocks: vec![
                Block::Text(format!(
                    "Scenario {}: {} correction step(s); instrument σ = {} µm per axis, {} reading(s) averaged. The error is the path's own component, as in the paper.",
                    scenario.name, result.iterations, noise, scenario.instrument.repeats
                )),
                table,
            ],
        },
        Section {
            heading: "Identifiability".into(),
            blocks: vec![Block::List(directions)],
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

/// The figures and sections of a report of measured data.
fn measured(inputs: &ReportInputs) -> Result<(Vec<Named>, Vec<Section>)> {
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
        let loaded = load_map(&map_path.display().to_string(), &read_text(map_path)?, &machine)?;
        let field = &loaded.field;
        figures.push(Named {
            kind: "error-map-after",
            path: None,
            figure: {
                let residual: Vec<(Pose<2>, Pose<2>)> = ms
                    .iter()
                    .zip(&nominal_poses)
                    .map(|(m, u)| {
                        Ok((
                            *u,
                            m.measured - loaded.machine.forward(&m.command)? - field.error(u),
                        ))
                    })
                    .collect::<Result<_, KinematicsError>>()?;
                stats.push(vec![
                    "after the map: measured − predicted".into(),
                    um(rms(&residual)),
                ]);
                scattered_error_figure("Residual after the compensation map", &g, &residual)
            },
            caption: format!(
                "|measured − map prediction| at each measured pose ({}).",
                map_path.display()
            ),
        });
        figures.push(Named {
            kind: "error-map-before",
            path: Some("map".into()),
            figure: error_map_figure("The compensation map: |e| over its region", &g, 30, |p| {
                field.contains(p).then(|| field.error(p))
            }),
            caption: "The forward error field of the map over the region it interpolates, with its vectors."
                .into(),
        });
    }
    if let Some(id_path) = &inputs.identified {
        let id = load_machine(
            &MachineArg {
                machine: Some(id_path.clone()),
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
            .zip(&nominal_poses)
            .map(|(m, u)| Ok((*u, m.measured - id.forward(&m.command)?)))
            .collect::<Result<_, KinematicsError>>()?;
        stats.push(vec![
            "identified model: measured − predicted".into(),
            um(rms(&residual)),
        ]);
        figures.push(Named {
            kind: "error-map-after",
            path: Some("identified".into()),
            figure: scattered_error_figure("Residual of the identified model", &g, &residual),
            caption: format!(
                "|measured − identified model| at each measured pose ({}).",
                id_path.display()
            ),
        });
        let commands: Vec<Command<2>> = ms.iter().map(|m| m.command).collect();
        let (j, names) = residual_jacobian(&id, &commands, &(0..13).collect::<Vec<_>>(), false)?;
        let a = analyze(&j, &names);
        figures.push(Named {
            kind: "singular-values",
            path: None,
            figure: singular_values_figure(&a),
            caption:
                "Identifiability of the 13 parameters from the measured poses, at the identified machine."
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
        blocks.push(Block::Text(
            "Combinations not (or only weakly) separable from these poses:".into(),
        ));
        blocks.push(Block::List(items));
        blocks.push(Block::Pre(pkcal_io::machine_to_toml(&id)));
    }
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
            Block::Text(format!("Measurements: {file} ({} poses). Machine:", ms.len())),
            Block::Pre(pkcal_io::machine_to_toml(&machine)),
        ],
    });
    Ok((figures, sections))
}

fn rms(errors: &[(Pose<2>, Pose<2>)]) -> f64 {
    if errors.is_empty() {
        return 0.0;
    }
    (errors.iter().map(|(_, e)| e.norm_squared()).sum::<f64>() / errors.len() as f64).sqrt() * 1e3
}

fn gather(inputs: &ReportInputs) -> Result<(Vec<Named>, Vec<Section>, String)> {
    if let Some(machine) = super::generic::other_kind(inputs.machine.as_deref())? {
        return super::generic::report::gather(inputs, &machine);
    }
    ensure!(
        inputs.real.is_none(),
        "--real: reports of a known real machine are drawn for kinds with a z axis (linear-delta, stewart); for a scissor-2015 the simulation report (--scenario) shows the real machine"
    );
    ensure!(
        inputs.heights.is_none(),
        "--heights: slices are drawn for kinds with a z axis (linear-delta, stewart); a scissor-2015 is planar"
    );
    if inputs.measurements.is_some() {
        let (f, s) = measured(inputs)?;
        Ok((f, s, "pkcal report: measured data".into()))
    } else {
        let (f, s, scenario) = simulation(inputs)?;
        Ok((f, s, format!("pkcal report: simulation {}", scenario.name)))
    }
}

fn inputs_of(inputs: &ReportInputs) -> Vec<&Path> {
    [
        inputs.scenario.as_deref(),
        inputs.machine.as_deref(),
        inputs.measurements.as_deref(),
        inputs.real.as_deref(),
        inputs.map.as_deref(),
        inputs.identified.as_deref(),
    ]
    .into_iter()
    .flatten()
    .collect()
}

pub fn report(args: &ReportArgs) -> Result<()> {
    ensure_distinct(&args.output, &inputs_of(&args.inputs))?;
    let (figures, sections, title) = gather(&args.inputs)?;
    let mut all = vec![Section {
        heading: "Figures".into(),
        blocks: figures
            .into_iter()
            .map(|n| Block::Figure(Box::new(n.figure), n.caption))
            .collect(),
    }];
    all.splice(0..0, sections.iter().take(1).cloned());
    all.extend(sections.into_iter().skip(1));
    let html = Report {
        title,
        meta: meta(),
        sections: all,
    }
    .to_html()?;
    write_atomic(&args.output, html.as_bytes(), args.force)?;
    eprintln!("report: wrote {}", args.output.display());
    Ok(())
}

/// The figure as PNG bytes: drawn in a private temporary folder (the renderer writes to a
/// path), read back, and the folder removed.
fn png_bytes(figure: &Figure, size: (u32, u32)) -> Result<Vec<u8>> {
    let scratch = tempfile::Builder::new()
        .prefix("pkcal-plot-")
        .tempdir()
        .context("cannot create a temporary folder for the PNG")?;
    let file = scratch.path().join("figure.png");
    to_png(figure, size, &file)?;
    std::fs::read(&file).with_context(|| format!("cannot read back {}", file.display()))
}

pub fn plot(args: &PlotArgs) -> Result<()> {
    ensure_distinct(&args.output, &inputs_of(&args.inputs))?;
    let (figures, _, _) = gather(&args.inputs)?;
    let wanted = args.path.clone();
    let fig = figures
        .into_iter()
        .find(|n| n.kind == args.kind && (wanted.is_none() || n.path == wanted))
        .with_context(|| match &wanted {
            Some(p) => format!("there is no {} figure for path `{p}` in these inputs", args.kind),
            None => format!(
                "there is no {} figure for these inputs ({})",
                args.kind,
                super::generic::report::why_missing(&args.kind)
            ),
        })?;
    let ext = args
        .output
        .extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase();
    let size = (1000, 620);
    match ext.as_str() {
        "svg" => write_atomic(&args.output, to_svg(&fig.figure, size)?.as_bytes(), args.force)?,
        "png" => write_atomic(&args.output, &png_bytes(&fig.figure, size)?, args.force)?,
        other => bail!(
            "{}: the output must end in .svg or .png, not .{other}",
            args.output.display()
        ),
    }
    eprintln!("plot: wrote {}", args.output.display());
    Ok(())
}

//! One module per command; `run` dispatches.

pub mod firmware;
mod generic;
mod kinds;
mod kinematics;
mod montecarlo;
mod parametric;
mod reach;
mod report;
pub mod simulate;
mod workflow;

use std::path::Path;

use anyhow::{Context, Result};
use pkcal_core::{AnyMachine, Geometry, Scissor};

use crate::cli::{Cli, Command, MachineArg};

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Machine { kind } => kinds::machine(kind),
        Command::Kinds { json } => kinds::kinds(json.json),
        Command::Ik {
            pose,
            real,
            machine,
            json,
        } => kinematics::ik(&load_any_machine(&machine)?, &pose, real, json.json),
        Command::Fk {
            command,
            guess,
            machine,
            json,
        } => kinematics::fk(
            &load_any_machine(&machine)?,
            &command,
            guess.as_deref(),
            json.json,
        ),
        Command::Workspace {
            grid,
            orientation,
            position,
            cells,
            output,
            force,
            machine,
            json,
        } => match load_any_machine(&machine)? {
            AnyMachine::Scissor(scissor) => {
                anyhow::ensure!(
                    orientation.is_none() && position.is_none(),
                    "--orientation and --position are for kinds whose pose has angles; scissor-2015 has none"
                );
                kinematics::workspace(&scissor, grid, output.as_deref(), force, json.json)
            }
            other => reach::workspace(
                &other,
                &reach::Request {
                    grid,
                    output: output.as_deref(),
                    force,
                    json: json.json,
                    orientation: orientation.as_deref(),
                    position: position.as_deref(),
                    cells,
                },
            ),
        },
        Command::Simulate(args) => simulate::simulate(&args),
        Command::Plan(args) => workflow::plan(&args),
        Command::Identify(args) => parametric::identify_cmd(&args),
        Command::Compare(args) => parametric::compare_cmd(&args),
        Command::Report(args) => report::report(&args),
        Command::Plot(args) => report::plot(&args),
        Command::Montecarlo(args) => montecarlo::montecarlo(&args),
        Command::Measure(args) => workflow::measure(&args),
        Command::Calibrate(args) => workflow::calibrate(&args),
        Command::Compensate(args) => workflow::compensate_cmd(&args),
        Command::Import(args) => firmware::import(&args),
        Command::Export(args) => firmware::export(&args),
        Command::Gcode(args) => firmware::gcode(&args),
        Command::Scenario(args) => {
            if let Some(kind) = &args.kind {
                out!("{}", generic::simulate::scenario_text(kind)?);
                return Ok(());
            }
            out!(
                "{}",
                pkcal_io::scenario_to_toml(&pkcal_sim::Scenario::paper_2015())
            );
            Ok(())
        }
    }
}

/// Reads a text file (at most `pkcal_io::input::MAX_INPUT_BYTES`: an endless device or
/// FIFO is refused once past it), naming it when it cannot be read. UTF-8 (a byte-order mark is
/// accepted and ignored) and UTF-16 with its byte-order mark (decoded) are read; UTF-16
/// without one, or any other encoding, is refused by name.
pub fn read_text(path: &Path) -> Result<String> {
    let bytes =
        pkcal_io::input::read_capped(path).with_context(|| format!("cannot read {}", path.display()))?;
    decode_text(&bytes).with_context(|| format!("{} cannot be read as text", path.display()))
}

/// The text of a file's bytes (see [`read_text`]).
fn decode_text(bytes: &[u8]) -> Result<String> {
    let utf16 = |big_endian: bool| -> Result<String> {
        let body = &bytes[2..];
        anyhow::ensure!(
            body.len() % 2 == 0,
            "UTF-16 with an odd number of bytes ({})",
            bytes.len()
        );
        let units = body.chunks_exact(2).map(|b| {
            if big_endian {
                u16::from_be_bytes([b[0], b[1]])
            } else {
                u16::from_le_bytes([b[0], b[1]])
            }
        });
        char::decode_utf16(units)
            .collect::<Result<String, _>>()
            .map_err(|e| anyhow::anyhow!("invalid UTF-16: {e}"))
    };
    match bytes {
        [0xFF, 0xFE, ..] => utf16(false),
        [0xFE, 0xFF, ..] => utf16(true),
        _ => {
            refuse_bare_utf16(bytes)?;
            match std::str::from_utf8(bytes) {
                Ok(text) => Ok(text.strip_prefix('\u{feff}').unwrap_or(text).to_owned()),
                Err(e) => anyhow::bail!(
                    "not UTF-8 text (byte {} is invalid): save it as UTF-8",
                    e.valid_up_to() + 1
                ),
            }
        }
    }
}

/// Refuses UTF-16 without a byte-order mark (every other byte of its start zero), which
/// would otherwise pass for UTF-8 full of NULs.
fn refuse_bare_utf16(bytes: &[u8]) -> Result<()> {
    let zeros = |start: usize| bytes.iter().skip(start).step_by(2).take(64).all(|b| *b == 0);
    if bytes.len() >= 4 && (zeros(0) || zeros(1)) {
        let order = if zeros(1) { "little" } else { "big" };
        anyhow::bail!("it looks like UTF-16 ({order}-endian) without a byte-order mark: save it as UTF-8");
    }
    Ok(())
}

/// The machine of `--machine` (any registered kind), or the built-in paper-2015 scissor
/// with no errors.
pub fn load_any_machine(arg: &MachineArg) -> Result<AnyMachine> {
    match &arg.machine {
        None => Ok(AnyMachine::Scissor(Scissor::nominal(Geometry::paper_2015()))),
        Some(path) => {
            let text = read_text(path)?;
            Ok(pkcal_io::machine_file::parse_any_machine(
                &path.display().to_string(),
                &text,
            )?)
        }
    }
}

/// The scissor machine of `--machine` (or the built-in one) for `pkcal {command}`, which
/// supports no other kind yet: a machine of another kind is refused by name.
pub fn load_machine(arg: &MachineArg, command: &str) -> Result<Scissor> {
    match load_any_machine(arg)? {
        AnyMachine::Scissor(scissor) => Ok(scissor),
        other => {
            let file = arg.machine.as_deref().map(Path::display);
            anyhow::bail!(
                "`pkcal {command}` supports only scissor-2015 machines so far; this file ({}) is {}",
                file.map_or_else(String::new, |f| f.to_string()),
                other.info().name
            )
        }
    }
}

/// Gross errors among measurements, as one line naming each by file and line, or `None`.
/// `located` holds the line to name for each measurement (a group's worst reading, see
/// `workflow::at_worst_readings`); `measurements` the groups' own first and last lines.
pub fn outlier_list(
    file: &str,
    measurements: &[pkcal_io::points::Measurement],
    located: &[pkcal_io::points::Measurement],
    outliers: &[pkcal_calib::maps::Outlier],
) -> Option<String> {
    if outliers.is_empty() {
        return None;
    }
    let rows: Vec<String> = outliers
        .iter()
        .map(|o| {
            let (m, named) = (&measurements[o.index], located[o.index].line);
            let off = o.residual * 1e3;
            if m.readings > 1 {
                // The test sees the mean; the named line is the reading farthest from the
                // prediction, the likeliest blunder of the group.
                format!(
                    "{file}:{named} ({off:.1} µm off; the worst of {} readings on lines {} to {})",
                    m.readings, m.line, m.last_line
                )
            } else {
                format!("{file}:{named} ({off:.1} µm off)")
            }
        })
        .collect();
    Some(format!(
        "{} gross error(s) among the measurements (robust residual test against the other measurements): {}",
        outliers.len(),
        rows.join(", ")
    ))
}

/// `--grid NXxNY` → (NX, NY), each a whole number of at least `min` (a spline needs 4 nodes
/// per axis, a plan of poses 2) and within the bounds of [`crate::cli::parse::grid_dims`].
pub fn parse_grid(text: &str, min: usize) -> Result<(usize, usize)> {
    crate::cli::parse::grid_dims(text, min).map_err(|e| anyhow::anyhow!("--grid {text:?}: {e}"))
}

#[cfg(test)]
mod tests {
    use super::decode_text;

    fn utf16(text: &str, big_endian: bool) -> Vec<u8> {
        let mut bytes = if big_endian {
            vec![0xFE, 0xFF]
        } else {
            vec![0xFF, 0xFE]
        };
        for u in text.encode_utf16() {
            bytes.extend(if big_endian {
                u.to_be_bytes()
            } else {
                u.to_le_bytes()
            });
        }
        bytes
    }

    #[test]
    fn utf16_with_a_mark_is_decoded_and_without_one_named() {
        let text = "x,y\n300,300 # é\n";
        assert_eq!(decode_text(&utf16(text, false)).expect("LE"), text);
        assert_eq!(decode_text(&utf16(text, true)).expect("BE"), text);
        let bare = &utf16(text, false)[2..];
        let e = decode_text(bare).expect_err("no mark").to_string();
        assert!(e.contains("UTF-16") && e.contains("little-endian"), "{e}");
        let e = decode_text(b"x,y\n3\xff0,1\n").expect_err("latin-1").to_string();
        assert!(e.contains("byte 6"), "{e}");
        assert_eq!(decode_text("\u{feff}x,y\n".as_bytes()).expect("BOM"), "x,y\n");
    }
}

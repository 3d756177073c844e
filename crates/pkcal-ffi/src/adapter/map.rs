//! Compensation maps behind the C ABI: version 2 (the core's own loader,
//! `pkcal_core::field::file`: stored coefficients, any kind whose poses have 1 to 6
//! coordinates) and version 1 (scissor only, read by `pkcal-io`, which refits the field
//! from the stored measurements; with the `v1-maps` feature, else refused), told apart by
//! the file's header.

use core::any::Any;

use pkcal_core::compensation::{Outside, compensate as compensate_pose};
use pkcal_core::field::Field;
use pkcal_core::field::file::{MapFile, MapFormatError};
use pkcal_core::{AnyMachine, Mechanism, with_machine};
#[cfg(feature = "v1-maps")]
use pkcal_io::map::{LoadedMap, MapFileError, load_map};

use super::{BatchFailure, MAP_TEXT, Machine, batch, compensation, error, kinematics, map_one};
use crate::status::{LoadError, PkcalStatus};

/// A loaded compensation map, with the machine it was loaded for.
#[derive(Debug, Clone)]
pub struct Map {
    content: Content,
    machine: AnyMachine,
    machine_serial: u64,
    // (M, N) of the machine: the widths of a compensation, without a dispatch per call.
    widths: (usize, usize),
}

/// What a map file gave.
#[derive(Debug, Clone)]
enum Content {
    /// Version 1 (scissor only): its machine and the field refitted from its measurements.
    #[cfg(feature = "v1-maps")]
    V1(Box<LoadedMap>),
    /// Version 2: the stored field, in the machine's pose dimension; the model is the
    /// machine the map was loaded for.
    V2(Box<AnyField>),
}

/// A version-2 field of 1 to 6 pose coordinates (`pkcal_core::field::MAX_DIMENSION`).
#[derive(Debug, Clone)]
enum AnyField {
    D1(Field<1>),
    D2(Field<2>),
    D3(Field<3>),
    D4(Field<4>),
    D5(Field<5>),
    D6(Field<6>),
}

impl AnyField {
    /// The field for a machine with `m` pose coordinates (1 to 6: the registered kinds').
    fn build(file: &MapFile, m: usize) -> Result<Self, MapFormatError> {
        Ok(match m {
            1 => Self::D1(file.field::<1>()?),
            2 => Self::D2(file.field::<2>()?),
            3 => Self::D3(file.field::<3>()?),
            4 => Self::D4(file.field::<4>()?),
            5 => Self::D5(file.field::<5>()?),
            _ => Self::D6(file.field::<6>()?),
        })
    }

    /// The field as `Field<M>`, if it has M coordinates (a comparison of type ids: no
    /// allocation, no lock).
    fn get<const M: usize>(&self) -> Option<&Field<M>> {
        let any: &dyn Any = match self {
            Self::D1(f) => f,
            Self::D2(f) => f,
            Self::D3(f) => f,
            Self::D4(f) => f,
            Self::D5(f) => f,
            Self::D6(f) => f,
        };
        any.downcast_ref::<Field<M>>()
    }
}

/// SHA-256 (hex, lower case) of the machine file of `machine` as pkcal writes it: the
/// `machine_sha256` that a version-2 map for this machine holds (the canonical file, not
/// the text loaded, so that comments and layout do not matter).
pub use pkcal_io::survey::machine_sha256;

/// Whether a text the core cannot parse is meant as a version-1 map (so that its syntax
/// error is reported by the version-1 reader, as before version 2 existed).
fn looks_like_version_1(text: &str) -> bool {
    text.contains("\"format_version\"") && !text.contains("\"version\"")
}

#[cfg(feature = "v1-maps")]
fn v1_error(e: &MapFileError) -> LoadError {
    match e {
        MapFileError::Syntax { line, column, .. } => error(PkcalStatus::Parse, *line, *column, e),
        MapFileError::Machine { .. } => error(PkcalStatus::MapMismatch, 0, 0, e),
        _ => error(PkcalStatus::InvalidMap, 0, 0, e),
    }
}

fn v2_error(e: &MapFormatError) -> LoadError {
    match e {
        MapFormatError::Syntax { line, column, .. } => error(
            PkcalStatus::Parse,
            *line,
            *column,
            format_args!("{MAP_TEXT}: {e}"),
        ),
        _ => error(PkcalStatus::InvalidMap, 0, 0, format_args!("{MAP_TEXT}: {e}")),
    }
}

/// A version-1 map: the scissor's, read and refitted by `pkcal-io`.
#[cfg(feature = "v1-maps")]
fn load_v1(text: &str, machine: &AnyMachine) -> Result<Content, LoadError> {
    let AnyMachine::Scissor(scissor) = machine else {
        let kind = machine.info().name;
        return Err(error(
            PkcalStatus::Unsupported,
            0,
            0,
            format_args!("{MAP_TEXT}: maps of format 1 exist for the scissor only, not for a {kind} machine"),
        ));
    };
    let loaded = load_map(MAP_TEXT, text, scissor).map_err(|e| v1_error(&e))?;
    Ok(Content::V1(Box::new(loaded)))
}

/// A version-1 map in a build without the `v1-maps` feature: refused.
#[cfg(not(feature = "v1-maps"))]
fn load_v1(_: &str, _: &AnyMachine) -> Result<Content, LoadError> {
    Err(v1_left_out())
}

/// The refusal of a version-1 map by a build without the `v1-maps` feature.
#[cfg_attr(feature = "v1-maps", allow(dead_code))]
fn v1_left_out() -> LoadError {
    error(
        PkcalStatus::Unsupported,
        0,
        0,
        format_args!(
            "{MAP_TEXT}: a version-1 map (`format_version` 1, the scissor's as `pkcal calibrate` writes it): loading it refits the field from its measurements, which this build of pkcal-ffi leaves out; build it with `--features v1-maps`"
        ),
    )
}

/// Checks that a version-2 map's kind, axes and machine digest are `machine`'s, and
/// builds its field in the machine's dimension.
fn load_v2(file: &MapFile, machine: &AnyMachine) -> Result<Content, LoadError> {
    let info = machine.info();
    if !info.is_named(&file.kind) {
        return Err(error(
            PkcalStatus::MapMismatch,
            0,
            0,
            format_args!(
                "{MAP_TEXT}: the map is for a {} machine, the machine given is a {}",
                file.kind, info.name
            ),
        ));
    }
    let axes = |names: &[String], want: &mut dyn Iterator<Item = &'static str>, key: &str| {
        let want: Vec<&str> = want.collect();
        if names.iter().map(String::as_str).eq(want.iter().copied()) {
            Ok(())
        } else {
            Err(error(
                PkcalStatus::InvalidMap,
                0,
                0,
                format_args!(
                    "{MAP_TEXT}: `{key}` is [{}]; a {} machine's are [{}]",
                    names.join(", "),
                    info.name,
                    want.join(", ")
                ),
            ))
        }
    };
    axes(&file.command_axes, &mut info.command_names(), "command_axes")?;
    axes(&file.pose_axes, &mut info.pose_names(), "pose_axes")?;
    let given = machine_sha256(machine);
    if file.machine_sha256 != given {
        return Err(error(
            PkcalStatus::MapMismatch,
            0,
            0,
            format_args!(
                "{MAP_TEXT}: the map was made for another machine (its `machine_sha256` is {}, the machine given has {given})",
                file.machine_sha256
            ),
        ));
    }
    // The axes are the kind's, so the pose dimension is the map's, 1 to 6 (MapFile::from_json
    // refuses other dimensions).
    let field = AnyField::build(file, file.pose_axes.len()).map_err(|e| v2_error(&e))?;
    Ok(Content::V2(Box::new(field)))
}

impl Map {
    /// Loads a map file (JSON) for `machine`: version 2 for any kind whose poses have 1 to
    /// 6 coordinates, version 1 for the scissor.
    ///
    /// # Errors
    /// `Parse` (syntax, with line and column), `InvalidMap` (format, version, digest,
    /// axes, content), `MapMismatch` (another machine or kind), `Unsupported` (a version-1
    /// map for a kind other than the scissor).
    pub fn from_json(text: &str, machine: &Machine) -> Result<Self, LoadError> {
        let content = match MapFile::from_json(text) {
            Ok(file) => load_v2(&file, &machine.machine)?,
            Err(MapFormatError::Version1) => load_v1(text, &machine.machine)?,
            Err(MapFormatError::Syntax { .. }) if looks_like_version_1(text) => {
                load_v1(text, &machine.machine)?
            }
            Err(e) => return Err(v2_error(&e)),
        };
        Ok(Self {
            content,
            machine: machine.machine.clone(),
            machine_serial: machine.serial,
            widths: machine.pose_to_command(),
        })
    }

    /// The widths of a compensation with this map: (M pose values in, N command values out)
    /// of the machine it was loaded for.
    #[must_use]
    #[inline]
    pub fn target_to_command(&self) -> (usize, usize) {
        self.widths
    }

    /// [`Map::compensate`] of `n` targets, row after row.
    ///
    /// # Errors
    /// `BadLength` (index 0) when `n` rows do not fit; else the first failure.
    pub fn compensate_batch(
        &self,
        machine: &Machine,
        n: usize,
        targets: &[f64],
        commands: &mut [f64],
        outside: Outside,
    ) -> Result<(), BatchFailure> {
        with_machine!(&self.machine, m => model_batch(m, n, targets, commands, |x, y| {
            self.compensate(machine, x, y, outside)
        }))
    }

    /// The command that puts the machine on `target`, as `pkcal compensate` computes it:
    /// the target checked against the workspace, the map's fixed point, the command checked.
    ///
    /// # Errors
    /// `MapMismatch` when `machine` is not the map's; `BadLength`, `NotFinite`,
    /// `OutsideWorkspace`, `OutsideMap`, `NoConvergence` or a kinematics failure.
    #[inline]
    pub fn compensate(
        &self,
        machine: &Machine,
        target: &[f64],
        command: &mut [f64],
        outside: Outside,
    ) -> Result<(), PkcalStatus> {
        if machine.serial != self.machine_serial && machine.machine != self.machine {
            return Err(PkcalStatus::MapMismatch);
        }
        match &self.content {
            #[cfg(feature = "v1-maps")]
            Content::V1(loaded) => compensate_with(&loaded.machine, &loaded.field, target, command, outside),
            Content::V2(field) => {
                with_machine!(&self.machine, m => compensate_v2(m, field, target, command, outside))
            }
        }
    }
}

/// [`compensate_with`] with the version-2 field of the model's dimension.
#[inline]
fn compensate_v2<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    model: &Mech,
    field: &AnyField,
    target: &[f64],
    command: &mut [f64],
    outside: Outside,
) -> Result<(), PkcalStatus> {
    // Built in the machine's dimension on loading: always found.
    let field = field.get::<M>().ok_or(PkcalStatus::MapMismatch)?;
    compensate_with(model, field, target, command, outside)
}

/// The target checked, the map's fixed point, the command checked.
#[inline]
fn compensate_with<Mech, F, const N: usize, const M: usize>(
    model: &Mech,
    field: &F,
    target: &[f64],
    command: &mut [f64],
    outside: Outside,
) -> Result<(), PkcalStatus>
where
    Mech: Mechanism<N, M>,
    F: pkcal_core::ErrorField<M>,
{
    map_one(target, command, |p| {
        model.check_pose(p).map_err(kinematics)?;
        let q = compensate_pose(model, field, p, outside).map_err(compensation)?;
        model.check_command(&q).map_err(kinematics)?;
        Ok(q)
    })
}

/// [`batch`] with the widths of `model` (targets of M values into commands of N).
fn model_batch<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    _: &Mech,
    n: usize,
    targets: &[f64],
    commands: &mut [f64],
    one: impl FnMut(&[f64], &mut [f64]) -> Result<(), PkcalStatus>,
) -> Result<(), BatchFailure> {
    batch::<M, N>(n, targets, commands, one)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What a build without `v1-maps` answers to a version-1 map (the tests themselves
    /// build with the feature, so the text is checked here).
    #[test]
    fn the_refusal_of_a_version_1_map_names_the_feature_to_build_with() {
        let e = v1_left_out().record();
        assert_eq!(e.code, PkcalStatus::Unsupported);
        let text = e.message_text();
        assert!(text.starts_with("(map text): a version-1 map"), "{text}");
        assert!(text.contains("`--features v1-maps`"), "{text}");
    }
}

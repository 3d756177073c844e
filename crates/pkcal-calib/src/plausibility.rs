//! Physical plausibility of measured data, checked before any map fit or identification.
//!
//! The measured error field e = measured − FK_ideal(command) of a real machine is bounded by
//! its geometry: the errors of a machine that is still the machine of its file (links,
//! offsets and scales off by at most a few millimetres or per mille) move its end effector
//! by millimetres over a workspace of hundreds. A file whose field is far beyond that is
//! not a measurement of this machine with these commands: a stuck instrument, two columns
//! swapped, the instrument's own frame (rotated, shifted), another unit, or a tracker's
//! "no reading" code. [`check`] refuses such data and says which of these explains it,
//! naming the file and its 1-based lines.
//!
//! # The bounds and why
//! Let W be the workspace size: the largest extent of the nominal workspace's bounding box
//! ([`Kind::pose_bounds`]) over the position axes (560 mm on `scissor-2015`).
//! - The **median** position error must be at most [`ERROR_SHARE`] · W (10 %, 56 mm on
//!   `scissor-2015`), the share of a link by which a machine file's length errors may be
//!   off at most. Over 200 machines drawn from the README's `tol.toml` (zero offsets ±2 mm,
//!   links 0.05 mm) the median error is at most 7.9 mm, 7× less; every fault above errs by
//!   10² mm or more (a frame rotated by a few degrees only, which errs less, is caught by
//!   the rotation limit below).
//!   The median, not the maximum, so that a few gross errors are left to the gross-error
//!   check (`--drop-outliers`, `--loss huber`), which names them.
//! - A single reading farther than [`ABSURD_SHARE`] · W (10⁴ W, 5.6 km on `scissor-2015`)
//!   from its pose, or of magnitude ≥ [`NO_READING`], is no reading at all.
//! - The readings must spread over at least [`STUCK_SHARE`] (1 %) of the commanded poses'
//!   spread: a machine that moves does not stand still for its instrument.
//! - The rigid transform that best maps the ideal poses onto the measured ones (Kabsch)
//!   must rotate by at most [`ROTATION_LIMIT_RAD`] (0.1 rad, 5.7°): a machine's own errors
//!   tilt its workspace by its rail tilt, at most 0.05 rad in a machine file. It does not
//!   apply when the frame is identified with the machine ([`Options::frame_free`]); the
//!   position bound then applies after the rigid fit.
//! - The best scale is no bound by itself (a scissor machine with ±5 mm zero offsets fits
//!   best at a scale 9 % off, within the position bound): when the position bound fails
//!   and a scale more than [`SCALE_LIMIT`] (5 %) off explains the data, the diagnosis is a
//!   unit mistake (inches: 25.4).
//! - Orientation axes (rad or deg): the median error at most [`ANGLE_LIMIT_RAD`].

mod align;
mod message;
#[cfg(test)]
mod tests;

use nalgebra::DMatrix;
use pkcal_core::kind::{Kind, Unit};
use pkcal_core::{Command, Pose};

pub use align::{Similarity, fit as fit_similarity};

/// Largest median position error, as a share of the workspace size.
pub const ERROR_SHARE: f64 = 0.1;
/// Farthest a single reading may lie from its pose, in workspace sizes.
pub const ABSURD_SHARE: f64 = 1e4;
/// A coordinate of this magnitude or more is a "no reading" code (some tracker software
/// writes 1.7e308, about `f64::MAX`), mm or the axis's unit.
pub const NO_READING: f64 = 1e300;
/// Smallest spread of the readings, as a share of the commanded poses' spread.
pub const STUCK_SHARE: f64 = 0.01;
/// Largest rotation between the machine's frame and the instrument's, rad.
pub const ROTATION_LIMIT_RAD: f64 = 0.1;
/// A best scale further than this from 1 that explains data beyond the position bound
/// names a unit mistake.
pub const SCALE_LIMIT: f64 = 0.05;
/// Largest median error of an orientation axis, rad.
pub const ANGLE_LIMIT_RAD: f64 = 0.1;
/// A swap of two columns is the diagnosis when it shrinks the median error this many times.
pub const SWAP_GAIN: f64 = 4.0;

/// Where the measurements come from: the file's name and each measurement's 1-based line
/// (empty: the measurements are numbered from 1).
#[derive(Debug, Clone, Copy)]
pub struct Source<'a> {
    /// The file, as named in messages.
    pub file: &'a str,
    /// The line of each measurement, 1-based.
    pub lines: &'a [usize],
}

impl Source<'_> {
    fn line(&self, k: usize) -> usize {
        self.lines.get(k).copied().unwrap_or(k + 1)
    }
}

/// How the data are to be used.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Options {
    /// The instrument's frame is fitted along with the machine (`identify --frame`): a rigid
    /// transform is no fault, and the bounds apply after the best rigid fit.
    pub frame_free: bool,
}

/// The figures of data found plausible.
#[derive(Debug, Clone, PartialEq)]
pub struct Plausible {
    /// Median position error (after the rigid fit when the frame is free), mm.
    pub median_error_mm: f64,
    /// Its limit, mm.
    pub limit_mm: f64,
    /// The workspace size W, mm.
    pub workspace_mm: f64,
    /// Rotation of the best rigid fit, deg (0 with fewer than 3 poses).
    pub rotation_deg: f64,
    /// The best scale (1 with fewer than 3 poses).
    pub scale: f64,
}

/// What is wrong with the data.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum Fault {
    /// No measurement at all.
    NoMeasurement,
    /// Commands and measured poses differ in number (a programming error).
    Mismatch {
        /// Commands.
        commands: usize,
        /// Measured poses.
        measured: usize,
    },
    /// Every command puts the machine at one pose: nothing to calibrate from.
    OnePose {
        /// Measurements.
        count: usize,
    },
    /// The nominal model cannot place a command.
    Kinematics {
        /// 1-based line.
        line: usize,
        /// Why.
        reason: String,
    },
    /// Readings that are not finite or are a "no reading" code.
    NoReading {
        /// Their lines.
        lines: Vec<usize>,
        /// The axis of the first.
        axis: &'static str,
        /// Its value.
        value: f64,
    },
    /// Readings absurdly far from their poses.
    Absurd {
        /// Their lines.
        lines: Vec<usize>,
        /// Distance of the first, mm.
        distance_mm: f64,
        /// The limit, mm.
        limit_mm: f64,
    },
    /// The readings hardly change while the machine moves.
    Stuck {
        /// The first and the last line.
        lines: [usize; 2],
        /// Spread of the readings (median distance from their median), mm.
        measured_mm: f64,
        /// Spread of the commanded poses, mm.
        commanded_mm: f64,
        /// The one reading when all are equal.
        reading: Option<Vec<f64>>,
    },
    /// Two pose columns exchanged.
    Swapped {
        /// The two axes.
        axes: [&'static str; 2],
        /// Median error as read, mm (or the axes' unit).
        before: f64,
        /// Median error with the two exchanged.
        after: f64,
    },
    /// Another unit: readings × `factor` are the machine's millimetres.
    Scale {
        /// The factor.
        factor: f64,
        /// Median error as read, mm.
        before_mm: f64,
        /// Median error after the best similarity transform, mm.
        after_mm: f64,
    },
    /// The instrument's frame is rotated or shifted against the machine's.
    Frame {
        /// Rotation, deg.
        angle_deg: f64,
        /// Offset (instrument = R·machine + offset), mm.
        offset_mm: Vec<f64>,
        /// Median error as read, mm.
        before_mm: f64,
        /// Median error after the rigid fit, mm.
        after_mm: f64,
    },
    /// The position errors are beyond what the geometry allows, and no single cause fits.
    Far {
        /// Median error, mm.
        median_mm: f64,
        /// The limit, mm.
        limit_mm: f64,
        /// The workspace size W, mm.
        workspace_mm: f64,
        /// Line of the largest error.
        worst_line: usize,
        /// The largest error, mm.
        worst_mm: f64,
    },
    /// An orientation axis errs beyond [`ANGLE_LIMIT_RAD`].
    AngleFar {
        /// The axis.
        axis: &'static str,
        /// Median error, rad.
        median_rad: f64,
    },
}

/// Implausible data: the file and what is wrong (see [`Fault`]'s words in `Display`).
#[derive(Debug, Clone, PartialEq)]
pub struct Implausible {
    /// The file.
    pub file: String,
    /// The limit of the median error, mm (0 when not computed).
    pub limit_mm: f64,
    /// What is wrong.
    pub fault: Fault,
}

impl std::error::Error for Implausible {}

/// The position and the orientation axes of a kind (units mm; rad or deg).
fn axes_of<K: Kind<N, M>, const N: usize, const M: usize>() -> (Vec<usize>, Vec<usize>) {
    let axes = K::INFO.pose_axes;
    let pos = (0..M.min(axes.len()))
        .filter(|&i| axes[i].unit == Unit::Millimetre)
        .collect();
    let ang = (0..M.min(axes.len()))
        .filter(|&i| matches!(axes[i].unit, Unit::Radian | Unit::Degree))
        .collect();
    (pos, ang)
}

/// Checks that `measured[k]` can be the real machine's pose at `commands[k]`: the
/// measured error field is bounded by the machine's geometry (see the module docs).
///
/// # Errors
/// [`Implausible`] naming the file, the lines and the likeliest cause.
pub fn check<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    commands: &[Command<N>],
    measured: &[Pose<M>],
    source: &Source<'_>,
    options: Options,
) -> Result<Plausible, Implausible> {
    let bounds = machine.pose_bounds();
    let (pos, ang) = axes_of::<K, N, M>();
    let workspace_mm = pos
        .iter()
        .map(|&i| bounds[i][1] - bounds[i][0])
        .fold(0.0, f64::max);
    let limit_mm = ERROR_SHARE * workspace_mm;
    let fail = |fault| Implausible {
        file: source.file.to_string(),
        limit_mm,
        fault,
    };
    if commands.len() != measured.len() {
        return Err(fail(Fault::Mismatch {
            commands: commands.len(),
            measured: measured.len(),
        }));
    }
    if measured.is_empty() {
        return Err(fail(Fault::NoMeasurement));
    }
    let ideal = commands
        .iter()
        .enumerate()
        .map(|(k, q)| {
            machine.ideal_forward(q).map_err(|e| {
                fail(Fault::Kinematics {
                    line: source.line(k),
                    reason: e.to_string(),
                })
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    let field = Field::new(&ideal, measured, &pos);
    readings::<K, N, M>(&field, measured, source, workspace_mm).map_err(fail)?;
    field.layout(source).map_err(fail)?;
    let names: Vec<&'static str> = pos.iter().map(|&i| K::INFO.pose_axes[i].name).collect();
    let verdict = field.verdict(limit_mm, &names, source, options).map_err(fail)?;
    check_angles::<K, N, M>(&ideal, measured, &ang, options).map_err(fail)?;
    Ok(Plausible {
        limit_mm,
        workspace_mm,
        ..verdict
    })
}

/// The median of some numbers (0 for none).
fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Non-finite, "no reading" and absurdly far readings.
fn readings<K: Kind<N, M>, const N: usize, const M: usize>(
    field: &Field,
    measured: &[Pose<M>],
    source: &Source<'_>,
    workspace_mm: f64,
) -> Result<(), Fault> {
    let axes = K::INFO.pose_axes;
    let mut no_reading: Vec<(usize, usize)> = Vec::new();
    for (k, p) in measured.iter().enumerate() {
        if let Some(i) = p.iter().position(|v| !(v.abs() < NO_READING)) {
            no_reading.push((k, i));
        }
    }
    if let Some(&(k, i)) = no_reading.first() {
        return Err(Fault::NoReading {
            lines: no_reading.iter().map(|(k, _)| source.line(*k)).collect(),
            axis: axes.get(i).map_or("?", |a| a.name),
            value: measured[k][i],
        });
    }
    let limit_mm = ABSURD_SHARE * workspace_mm;
    let far: Vec<usize> = (0..measured.len())
        .filter(|&k| field.error(k) > limit_mm)
        .collect();
    match far.first() {
        Some(&k) => Err(Fault::Absurd {
            lines: far.iter().map(|k| source.line(*k)).collect(),
            distance_mm: field.error(k),
            limit_mm,
        }),
        None => Ok(()),
    }
}

/// The median error of each orientation axis, against [`ANGLE_LIMIT_RAD`].
fn check_angles<K: Kind<N, M>, const N: usize, const M: usize>(
    ideal: &[Pose<M>],
    measured: &[Pose<M>],
    ang: &[usize],
    options: Options,
) -> Result<(), Fault> {
    if options.frame_free {
        return Ok(());
    }
    for &i in ang {
        let axis = K::INFO.pose_axes[i];
        let to_rad = if axis.unit == Unit::Degree {
            1f64.to_radians()
        } else {
            1.0
        };
        let median_rad = median(
            ideal
                .iter()
                .zip(measured)
                .map(|(a, b)| ((b[i] - a[i]) * to_rad).abs())
                .collect(),
        );
        if median_rad > ANGLE_LIMIT_RAD {
            return Err(Fault::AngleFar {
                axis: axis.name,
                median_rad,
            });
        }
    }
    Ok(())
}

/// The position coordinates of the ideal and the measured poses, D×n each.
struct Field {
    ideal: DMatrix<f64>,
    measured: DMatrix<f64>,
}

impl Field {
    fn new<const M: usize>(ideal: &[Pose<M>], measured: &[Pose<M>], pos: &[usize]) -> Self {
        let take = |p: &[Pose<M>]| DMatrix::from_fn(pos.len(), p.len(), |r, c| p[c][pos[r]]);
        Self {
            ideal: take(ideal),
            measured: take(measured),
        }
    }

    /// The position error of measurement k, mm.
    fn error(&self, k: usize) -> f64 {
        (self.measured.column(k) - self.ideal.column(k)).norm()
    }

    /// Median distance of the columns from their coordinate-wise median, mm.
    fn spread(points: &DMatrix<f64>) -> f64 {
        let centre: Vec<f64> = (0..points.nrows())
            .map(|r| median(points.row(r).iter().copied().collect()))
            .collect();
        let centre = nalgebra::DVector::from_vec(centre);
        median(points.column_iter().map(|c| (c - &centre).norm()).collect())
    }

    /// Enough distinct poses, and readings that move with them.
    fn layout(&self, source: &Source<'_>) -> Result<(), Fault> {
        let n = self.ideal.ncols();
        let first = self.ideal.column(0);
        if n >= 2 && self.ideal.column_iter().all(|c| (c - first).norm() <= 1e-9) {
            return Err(Fault::OnePose { count: n });
        }
        let commanded_mm = Self::spread(&self.ideal);
        let measured_mm = Self::spread(&self.measured);
        if n >= 2 && measured_mm < STUCK_SHARE * commanded_mm {
            let first = self.measured.column(0).clone_owned();
            let same = self.measured.column_iter().all(|c| c == first);
            return Err(Fault::Stuck {
                lines: [source.line(0), source.line(n - 1)],
                measured_mm,
                commanded_mm,
                reading: same.then(|| first.iter().copied().collect()),
            });
        }
        Ok(())
    }
}

mod verdict;

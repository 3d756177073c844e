//! Splitting a path of targets so that the compensated motion stays near its straight lines.
//!
//! A path is a list of targets joined by straight lines in the kind's pose coordinates
//! (`x,y` for the scissor, `x,y,z` for the linear delta, `x,y,z,a,b,c` for the Stewart
//! platform: a straight line in position and in the three angles). The controller moves
//! linearly in its commands between two consecutive commands; the real pose along that
//! motion leaves the straight line. Every segment is halved at its target midpoint until
//! the real pose at [`SAMPLES`] interior commands (fractions k/8, k = 1..7) lies within the
//! tolerance of the segment, or [`MAX_DEPTH`] halvings fail to get there.
//!
//! # The deviation
//! The deviation of a pose p from the segment a → b is
//! `|Δposition| + lever_mm · θ`, where, at the point s = a + t·(b − a) of the segment,
//! Δposition is the part of the kind's pose error [`Kind::pose_error`]`(p, s)` in
//! millimetres (all of it for the scissor and the delta) and θ the rotation angle (rad)
//! between the orientations of p and s (the norm of the angular part, in degrees, × π/180;
//! the Stewart's pose error is the true rotation vector). For a rigid body this bounds the
//! displacement of every point within `lever_mm` of its origin: a point at radius r ≤ lever
//! moves by at most |Δposition| + r·θ. `t` is the projection of p onto the segment in the
//! chart (angles weighted by the lever) clamped to [0, 1]; any t gives an upper bound of the
//! deviation from the nearest point, so the test is conservative. For position-only kinds
//! this is the Euclidean distance from p to the segment.

use pkcal_core::kind::Unit;
use pkcal_core::{Command, Kind, Pose};

/// Interior commands checked on every piece (fractions k/8 of the command segment).
pub const SAMPLES: usize = 7;

/// Halvings of one path segment before [`split_path`] gives up (2³⁰ pieces).
pub const MAX_DEPTH: usize = 30;

/// The tolerance of a split path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PathTolerance {
    /// The largest deviation from the straight path, mm.
    pub tolerance_mm: f64,
    /// The lever arm that turns a rotation into a length, mm (see the module docs):
    /// the radius of the moving body's points that must stay within the tolerance.
    /// Unused by kinds without angles.
    pub lever_mm: f64,
}

/// A segment of the path that cannot be kept within the tolerance.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error(
    "cannot keep the path from target {from} to target {to} (0-based) within {tolerance_um} µm: after {MAX_DEPTH} halvings the piece from ({from_pose}) to ({to_pose}) still deviates by {deviation_um:.4} µm"
)]
pub struct OutOfTolerance {
    /// The index of the segment's first target (0-based), in the input order.
    pub from: usize,
    /// The index of its last target.
    pub to: usize,
    /// The start of the piece that failed, as `x = …, y = …`.
    pub from_pose: String,
    /// Its end.
    pub to_pose: String,
    /// The tolerance, µm.
    pub tolerance_um: f64,
    /// The deviation of the last piece tried, µm.
    pub deviation_um: f64,
}

/// A rule of [`split_path`]'s input it refuses.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum BadPath {
    /// Fewer than two targets.
    #[error("a path needs at least two targets (this one has {count})")]
    TooShort {
        /// Targets given.
        count: usize,
    },
    /// A tolerance or lever that is not a finite number > 0 (≥ 0 for the lever).
    #[error("{name} {value}: must be a finite number {limit}")]
    Tolerance {
        /// `tolerance` or `lever`.
        name: &'static str,
        /// The value given, mm.
        value: f64,
        /// The rule (`> 0 mm`).
        limit: &'static str,
    },
}

/// The weight of each pose coordinate in the deviation chart: 1 for lengths, the lever in
/// mm per degree for angles (a radian counts as `lever_mm` millimetres).
fn weights<K: Kind<N, M>, const N: usize, const M: usize>(lever_mm: f64) -> [Option<f64>; M] {
    core::array::from_fn(|k| match K::INFO.pose_axes.get(k).map(|a| a.unit) {
        Some(Unit::Degree) => Some(lever_mm.to_radians()),
        Some(Unit::Radian) => Some(lever_mm),
        _ => None,
    })
}

/// The deviation (mm) of pose `p` from the segment `a` → `b` (see the module docs).
#[must_use]
pub fn deviation<K: Kind<N, M>, const N: usize, const M: usize>(
    kind: &K,
    lever_mm: f64,
    p: &Pose<M>,
    a: &Pose<M>,
    b: &Pose<M>,
) -> f64 {
    let w = weights::<K, N, M>(lever_mm);
    let chart = |e: Pose<M>| Pose::<M>::from_fn(|k, _| w[k].map_or(e[k], |w| e[k] * w));
    let ab = chart(kind.pose_error(b, a));
    let len_sq = ab.norm_squared();
    let t = if len_sq > 0.0 {
        (chart(kind.pose_error(p, a)).dot(&ab) / len_sq).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let at = |t: f64| split_norm(&w, &kind.pose_error(p, &(a + (b - a) * t)));
    let first = at(t);
    if w.iter().all(Option::is_none) {
        return first;
    }
    // Angles make the chart curved: the projection is only a first guess.
    first.min(golden_min(&at))
}

/// |position part| + |weighted angle part| of a pose error.
fn split_norm<const M: usize>(w: &[Option<f64>; M], e: &Pose<M>) -> f64 {
    let (mut position_sq, mut angle) = (0.0, 0.0f64);
    for k in 0..M {
        match w[k] {
            None => position_sq += e[k] * e[k],
            Some(w) => angle = angle.hypot(e[k] * w),
        }
    }
    position_sq.sqrt() + angle
}

/// The smallest value of `f` on [0, 1] found by 60 steps of a golden-section search (exact
/// for a unimodal `f` to 1e-12 of the interval; an upper bound of the minimum always).
fn golden_min(f: &impl Fn(f64) -> f64) -> f64 {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let (mut lo, mut hi) = (0.0, 1.0);
    let (mut x1, mut x2) = (hi - r * (hi - lo), lo + r * (hi - lo));
    let (mut f1, mut f2) = (f(x1), f(x2));
    for _ in 0..60 {
        if f1 <= f2 {
            (hi, x2, f2) = (x2, x1, f1);
            x1 = hi - r * (hi - lo);
            f1 = f(x1);
        } else {
            (lo, x1, f1) = (x1, x2, f2);
            x2 = lo + r * (hi - lo);
            f2 = f(x2);
        }
    }
    f1.min(f2).min(f(0.0)).min(f(1.0))
}

/// The largest deviation (mm) of the real poses at the [`SAMPLES`] interior commands of
/// the piece `a` → `b` from the straight piece.
///
/// # Errors
/// The first error of `real`.
pub fn piece_deviation<K, E, const N: usize, const M: usize>(
    kind: &K,
    lever_mm: f64,
    a: &(Pose<M>, Command<N>),
    b: &(Pose<M>, Command<N>),
    real: &impl Fn(&Command<N>) -> Result<Pose<M>, E>,
) -> Result<f64, E>
where
    K: Kind<N, M>,
{
    let mut worst = 0.0f64;
    for k in 1..=SAMPLES {
        let s = k as f64 / (SAMPLES + 1) as f64;
        let q = a.1 + (b.1 - a.1) * s;
        worst = worst.max(deviation(kind, lever_mm, &real(&q)?, &a.0, &b.0));
    }
    Ok(worst)
}

/// Splits the path through `targets` (each with its command) so that the real motion
/// between consecutive commands stays within `tol` of the straight lines; gives the
/// targets and commands of the split path, the given ones included, in order.
///
/// `solve(segment, pose)` gives the command of a new target on segment `segment` (the
/// index of its first target); `real(command)` the real pose the machine reaches there
/// (the model and map's prediction). Both are the caller's, so errors keep its context.
///
/// # Errors
/// [`BadPath`] on a path or tolerance it refuses, [`OutOfTolerance`] when a segment cannot
/// be kept within the tolerance, and the errors of `solve` and `real`.
pub fn split_path<K, E, const N: usize, const M: usize>(
    kind: &K,
    targets: &[(Pose<M>, Command<N>)],
    tol: PathTolerance,
    solve: &mut impl FnMut(usize, &Pose<M>) -> Result<Command<N>, E>,
    real: &impl Fn(&Command<N>) -> Result<Pose<M>, E>,
) -> Result<Vec<(Pose<M>, Command<N>)>, E>
where
    K: Kind<N, M>,
    E: From<BadPath> + From<OutOfTolerance>,
{
    check(targets.len(), tol)?;
    let mut out = vec![targets[0]];
    for (k, w) in targets.windows(2).enumerate() {
        let mut piece = Piece {
            kind,
            tol,
            segment: k,
            solve: &mut *solve,
            real,
            out: &mut out,
        };
        piece.split(w[0], w[1], 0)?;
    }
    Ok(out)
}

fn check(count: usize, tol: PathTolerance) -> Result<(), BadPath> {
    if count < 2 {
        return Err(BadPath::TooShort { count });
    }
    if !(tol.tolerance_mm.is_finite() && tol.tolerance_mm > 0.0) {
        return Err(BadPath::Tolerance {
            name: "tolerance",
            value: tol.tolerance_mm,
            limit: "> 0 mm",
        });
    }
    if !(tol.lever_mm.is_finite() && tol.lever_mm >= 0.0) {
        return Err(BadPath::Tolerance {
            name: "lever",
            value: tol.lever_mm,
            limit: "≥ 0 mm",
        });
    }
    Ok(())
}

/// One segment being split: the context of the recursion.
struct Piece<'a, K, S, R, const N: usize, const M: usize> {
    kind: &'a K,
    tol: PathTolerance,
    segment: usize,
    solve: &'a mut S,
    real: &'a R,
    out: &'a mut Vec<(Pose<M>, Command<N>)>,
}

impl<K, S, R, E, const N: usize, const M: usize> Piece<'_, K, S, R, N, M>
where
    K: Kind<N, M>,
    S: FnMut(usize, &Pose<M>) -> Result<Command<N>, E>,
    R: Fn(&Command<N>) -> Result<Pose<M>, E>,
    E: From<OutOfTolerance>,
{
    /// Appends the split piece `a` → `b` after `a`, halving it at its target midpoint
    /// until it is within the tolerance.
    fn split(&mut self, a: (Pose<M>, Command<N>), b: (Pose<M>, Command<N>), depth: usize) -> Result<(), E> {
        let worst = piece_deviation(self.kind, self.tol.lever_mm, &a, &b, self.real)?;
        if worst <= self.tol.tolerance_mm {
            self.out.push(b);
            return Ok(());
        }
        if depth >= MAX_DEPTH {
            return Err(self.out_of_tolerance(&a.0, &b.0, worst).into());
        }
        let mid = (a.0 + b.0) / 2.0;
        let m = (mid, (self.solve)(self.segment, &mid)?);
        self.split(a, m, depth + 1)?;
        self.split(m, b, depth + 1)
    }

    fn out_of_tolerance(&self, a: &Pose<M>, b: &Pose<M>, worst_mm: f64) -> OutOfTolerance {
        OutOfTolerance {
            from: self.segment,
            to: self.segment + 1,
            from_pose: pose_text::<K, N, M>(a),
            to_pose: pose_text::<K, N, M>(b),
            tolerance_um: self.tol.tolerance_mm * 1e3,
            deviation_um: worst_mm * 1e3,
        }
    }
}

/// `x = …, y = …` in the kind's pose axis names.
fn pose_text<K: Kind<N, M>, const N: usize, const M: usize>(p: &Pose<M>) -> String {
    let parts: Vec<String> = K::INFO
        .pose_names()
        .zip(p.iter())
        .map(|(n, v)| format!("{n} = {v}"))
        .collect();
    parts.join(", ")
}

/// The lever of a machine's orientation deviation (mm): the Stewart platform's largest
/// platform-joint radius (the platform's points that the tolerance covers), 0 for kinds
/// without angles.
#[must_use]
pub fn default_lever_mm(machine: &pkcal_core::AnyMachine) -> f64 {
    match machine {
        pkcal_core::AnyMachine::Stewart(s) => s
            .geometry()
            .platform_joints()
            .iter()
            .map(|p| p.iter().map(|v| v * v).sum::<f64>().sqrt())
            .fold(0.0, f64::max),
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests;

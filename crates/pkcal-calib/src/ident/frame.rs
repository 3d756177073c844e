//! The instrument's frame for the 3-D kinds (linear delta, Stewart platform): a tracker or
//! a CMM measures in its own frame, not the machine's.
//!
//! A [`RigidFrame`] maps a machine pose into the instrument's frame:
//! p_instrument = R·p_machine + t, with t = (tx, ty, tz) in mm and R = Rz(rz)·Ry(ry)·Rx(rx),
//! fixed-axis angles in degrees applied x first (LinuxCNC's roll-pitch-yaw order, the
//! convention of the Stewart platform's pose angles: `pkcal_core::stewart::rotation`). A
//! pose with orientation (`[x, y, z, a, b, c]`) is rotated too: R_instrument = R·R_pose, its
//! angles written back on the principal branch.
//!
//! [`Framed`] is a machine seen through a frame: a [`Kind`] whose error parameters are the
//! machine's followed by the six of [`FRAME_PARAMS`], so that the generic identification
//! fits the frame jointly with the parameters (its Jacobian columns are analytic:
//! [`RigidFrame::derivatives`]). [`FrameKind`] names the kinds that have one.

use nalgebra::{DMatrix, Matrix3, SMatrix, Vector3};
use pkcal_core::kind::{GeometryValues, KindInfo, Param, Unit, check_param_count};
use pkcal_core::stewart::rotation::{rpy_matrix, rpy_of, rpy_rate_matrix, skew};
use pkcal_core::{Command, InvalidModel, Kind, KinematicsError, LinearDelta, Mechanism, Pose, Stewart};

/// Names of the frame's parameters, appended after the kind's own by [`Framed`]:
/// translation (mm), then fixed-axis angles about x, y, z (degrees).
pub const FRAME_PARAMS: [&str; 6] = [
    "frame_tx", "frame_ty", "frame_tz", "frame_rx", "frame_ry", "frame_rz",
];

const FRAME_TABLE: [Param; 6] = [
    Param::new(
        "frame_tx",
        Unit::Millimetre,
        1.0,
        "instrument frame: translation along x",
    ),
    Param::new(
        "frame_ty",
        Unit::Millimetre,
        1.0,
        "instrument frame: translation along y",
    ),
    Param::new(
        "frame_tz",
        Unit::Millimetre,
        1.0,
        "instrument frame: translation along z",
    ),
    Param::new(
        "frame_rx",
        Unit::Degree,
        0.1,
        "instrument frame: rotation about x (first)",
    ),
    Param::new(
        "frame_ry",
        Unit::Degree,
        0.1,
        "instrument frame: rotation about y",
    ),
    Param::new(
        "frame_rz",
        Unit::Degree,
        0.1,
        "instrument frame: rotation about z (last)",
    ),
];

/// A rigid transform from the machine's frame to the instrument's (see the module's doc).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RigidFrame {
    /// (tx, ty, tz), mm.
    pub translation_mm: [f64; 3],
    /// (rx, ry, rz), degrees: R = Rz(rz)·Ry(ry)·Rx(rx).
    pub rotation_deg: [f64; 3],
}

fn position<const M: usize>(p: &Pose<M>) -> Vector3<f64> {
    Vector3::new(p[0], p[1], p[2])
}

impl RigidFrame {
    /// The frame of parameters `[tx, ty, tz, rx, ry, rz]` (mm, degrees); missing values
    /// are 0.
    #[must_use]
    pub fn from_params(v: &[f64]) -> Self {
        let at = |k: usize| v.get(k).copied().unwrap_or(0.0);
        Self {
            translation_mm: [at(0), at(1), at(2)],
            rotation_deg: [at(3), at(4), at(5)],
        }
    }

    /// `[tx, ty, tz, rx, ry, rz]` (mm, degrees).
    #[must_use]
    pub fn params(&self) -> [f64; 6] {
        let ([x, y, z], [a, b, c]) = (self.translation_mm, self.rotation_deg);
        [x, y, z, a, b, c]
    }

    /// R = Rz(rz)·Ry(ry)·Rx(rx).
    #[must_use]
    pub fn rotation(&self) -> Matrix3<f64> {
        let [a, b, c] = self.rotation_deg.map(f64::to_radians);
        rpy_matrix(a, b, c)
    }

    /// The inverse transform (instrument → machine) as a frame of its own.
    #[must_use]
    pub fn inverse(&self) -> Self {
        let rt = self.rotation().transpose();
        let t = -(rt * Vector3::from(self.translation_mm));
        Self {
            translation_mm: [t.x, t.y, t.z],
            rotation_deg: rpy_of(&rt).map(f64::to_degrees),
        }
    }

    /// A machine pose seen in the instrument's frame. Poses of fewer than three coordinates
    /// are returned unchanged (no 3-D kind has them); the angles 3..6 of a 6-D pose are
    /// rotated (LinuxCNC's degrees), each angle
    /// kept within half a turn of the input's.
    #[must_use]
    pub fn to_instrument<const M: usize>(&self, p: &Pose<M>) -> Pose<M> {
        transform(&self.rotation(), &Vector3::from(self.translation_mm), p)
    }

    /// An instrument reading in the machine's frame (the inverse of
    /// [`RigidFrame::to_instrument`]).
    #[must_use]
    pub fn to_machine<const M: usize>(&self, p: &Pose<M>) -> Pose<M> {
        let rt = self.rotation().transpose();
        let t = -(rt * Vector3::from(self.translation_mm));
        transform(&rt, &t, p)
    }

    /// ∂to_instrument(p)/∂p (M×M) and ∂to_instrument(p)/∂(frame parameters) (M×6), in the
    /// raw pose coordinates (mm, and degrees for the angles), analytic: with ω = E·α̇ the
    /// angular velocity of R = Rz·Ry·Rx (E: `rpy_rate_matrix`), ∂(R·p)/∂α = −[R·p]×·E, and
    /// the angles of R·R_p move by E′⁻¹·R·E_p per degree of the pose's and by E′⁻¹·E per
    /// degree of the frame's (E′ at the result's angles).
    ///
    /// # Errors
    /// [`KinematicsError::Singular`] when the rotated orientation is at gimbal lock
    /// (pitch ±90°, where its angles have no derivative).
    pub fn derivatives<const M: usize>(
        &self,
        p: &Pose<M>,
    ) -> Result<(SMatrix<f64, M, M>, SMatrix<f64, M, 6>), KinematicsError> {
        let mut dp = SMatrix::<f64, M, M>::identity();
        let mut df = SMatrix::<f64, M, 6>::zeros();
        if M < 3 {
            return Ok((dp, df));
        }
        let r = self.rotation();
        let [_, pitch, yaw] = self.rotation_deg.map(f64::to_radians);
        let e = rpy_rate_matrix(pitch, yaw);
        let turn = -skew(&(r * position(p))) * e * 1f64.to_radians();
        for (a, b) in (0..3).flat_map(|a| (0..3).map(move |b| (a, b))) {
            dp[(a, b)] = r[(a, b)];
            df[(a, b)] = if a == b { 1.0 } else { 0.0 };
            df[(a, 3 + b)] = turn[(a, b)];
        }
        if M >= 6 {
            let (pose_rate, frame_rate) = angle_rates(&r, &e, p)?;
            for (a, b) in (0..3).flat_map(|a| (0..3).map(move |b| (a, b))) {
                dp[(3 + a, 3 + b)] = pose_rate[(a, b)];
                df[(3 + a, 3 + b)] = frame_rate[(a, b)];
            }
        }
        Ok((dp, df))
    }
}

/// ∂(angles of R·R_p)/∂(angles of p) and /∂(frame angles), degrees per degree.
fn angle_rates<const M: usize>(
    r: &Matrix3<f64>,
    e: &Matrix3<f64>,
    p: &Pose<M>,
) -> Result<(Matrix3<f64>, Matrix3<f64>), KinematicsError> {
    let [a, b, c] = [p[3], p[4], p[5]].map(f64::to_radians);
    let e_pose = rpy_rate_matrix(b, c);
    let [_, b2, c2] = rpy_of(&(r * rpy_matrix(a, b, c)));
    let inverse = rpy_rate_matrix(b2, c2)
        .try_inverse()
        .ok_or(KinematicsError::Singular {
            determinant: b2.cos(),
        })?;
    Ok((inverse * r * e_pose, inverse * e))
}

/// p ↦ (r·p + t, and the angles of r·R_p for a 6-D pose).
fn transform<const M: usize>(r: &Matrix3<f64>, t: &Vector3<f64>, p: &Pose<M>) -> Pose<M> {
    let mut out = *p;
    if M < 3 {
        return out;
    }
    let moved = r * position(p) + t;
    out[0] = moved.x;
    out[1] = moved.y;
    out[2] = moved.z;
    if M >= 6 {
        let [a, b, c] = [p[3], p[4], p[5]].map(f64::to_radians);
        let angles = rpy_of(&(r * rpy_matrix(a, b, c)));
        for k in 0..3 {
            out[3 + k] = nearest_turn(angles[k].to_degrees(), p[3 + k]);
        }
    }
    out
}

/// `angle` (degrees) plus the whole turns that bring it nearest `reference`: a pose
/// beyond ±180° stays beyond (and is refused by the workspace as such).
fn nearest_turn(angle: f64, reference: f64) -> f64 {
    let turns = ((reference - angle) / 360.0).round();
    if turns.is_finite() {
        angle + 360.0 * turns
    } else {
        angle
    }
}

/// A kind whose measurements can be taken in an instrument's frame: its description with
/// the six [`FRAME_PARAMS`] appended to its parameters.
pub trait FrameKind<const N: usize, const M: usize>: Kind<N, M> {
    /// The kind's [`KindInfo`] with the frame's parameters after its own.
    const FRAMED_INFO: &'static KindInfo;
    /// The names of [`FrameKind::FRAMED_INFO`]'s parameters.
    const FRAMED_NAMES: &'static [&'static str];
}

/// `a` followed by `b`, at compile time (`T` = the sum of the lengths).
const fn concat<const T: usize>(a: &[Param], b: &[Param]) -> [Param; T] {
    assert!(a.len() + b.len() == T, "concat: wrong length");
    let mut out = [b[0]; T];
    let mut i = 0;
    while i < T {
        out[i] = if i < a.len() { a[i] } else { b[i - a.len()] };
        i += 1;
    }
    out
}

const fn names<const T: usize>(p: &[Param; T]) -> [&'static str; T] {
    let mut out = [""; T];
    let mut i = 0;
    while i < T {
        out[i] = p[i].name;
        i += 1;
    }
    out
}

const DELTA_PARAMS: [Param; 27] = concat(<LinearDelta as Kind<3, 3>>::INFO.params, &FRAME_TABLE);
const DELTA_NAMES: [&str; 27] = names(&DELTA_PARAMS);
const DELTA_INFO: KindInfo = KindInfo {
    params: &DELTA_PARAMS,
    ..*<LinearDelta as Kind<3, 3>>::INFO
};
const STEWART_PARAMS: [Param; 54] = concat(<Stewart as Kind<6, 6>>::INFO.params, &FRAME_TABLE);
const STEWART_NAMES: [&str; 54] = names(&STEWART_PARAMS);
const STEWART_INFO: KindInfo = KindInfo {
    params: &STEWART_PARAMS,
    ..*<Stewart as Kind<6, 6>>::INFO
};

impl FrameKind<3, 3> for LinearDelta {
    const FRAMED_INFO: &'static KindInfo = &DELTA_INFO;
    const FRAMED_NAMES: &'static [&'static str] = &DELTA_NAMES;
}

impl FrameKind<6, 6> for Stewart {
    const FRAMED_INFO: &'static KindInfo = &STEWART_INFO;
    const FRAMED_NAMES: &'static [&'static str] = &STEWART_NAMES;
}

/// A machine measured in an instrument's frame: its poses are those of `machine` carried
/// by `frame`; its parameters are the machine's, then the frame's (see the module's doc).
#[derive(Debug, Clone, PartialEq)]
pub struct Framed<K> {
    /// The machine, in its own frame.
    pub machine: K,
    /// Machine → instrument.
    pub frame: RigidFrame,
}

impl<K: FrameKind<N, M>, const N: usize, const M: usize> Mechanism<N, M> for Framed<K> {
    fn param_names(&self) -> &'static [&'static str] {
        K::FRAMED_NAMES
    }

    fn params(&self) -> Vec<f64> {
        let mut p = self.machine.params();
        p.extend(self.frame.params());
        p
    }

    fn with_params(&self, params: &[f64]) -> Self {
        let own = K::INFO.params.len();
        Self {
            machine: self.machine.with_params(&params[..own]),
            frame: RigidFrame::from_params(&params[own..]),
        }
    }

    fn ideal_inverse(&self, pose: &Pose<M>) -> Result<Command<N>, KinematicsError> {
        self.machine.ideal_inverse(&self.frame.to_machine(pose))
    }

    fn ideal_forward(&self, command: &Command<N>) -> Result<Pose<M>, KinematicsError> {
        Ok(self.frame.to_instrument(&self.machine.ideal_forward(command)?))
    }

    fn ideal_jacobian(&self, command: &Command<N>) -> Result<SMatrix<f64, M, N>, KinematicsError> {
        let (dp, _) = self.frame.derivatives(&self.machine.ideal_forward(command)?)?;
        Ok(dp * self.machine.ideal_jacobian(command)?)
    }

    fn forward(&self, command: &Command<N>) -> Result<Pose<M>, KinematicsError> {
        Ok(self.frame.to_instrument(&self.machine.forward(command)?))
    }

    fn jacobian(&self, command: &Command<N>) -> Result<SMatrix<f64, M, N>, KinematicsError> {
        let (dp, _) = self.frame.derivatives(&self.machine.forward(command)?)?;
        Ok(dp * self.machine.jacobian(command)?)
    }

    fn param_jacobian(&self, command: &Command<N>) -> Result<DMatrix<f64>, KinematicsError> {
        let (dp, df) = self.frame.derivatives(&self.machine.forward(command)?)?;
        let own = DMatrix::from_fn(M, M, |a, b| dp[(a, b)]) * self.machine.param_jacobian(command)?;
        let mut j = DMatrix::zeros(M, own.ncols() + 6);
        j.columns_mut(0, own.ncols()).copy_from(&own);
        j.columns_mut(own.ncols(), 6)
            .copy_from(&DMatrix::from_fn(M, 6, |a, b| df[(a, b)]));
        Ok(j)
    }

    fn check_command(&self, command: &Command<N>) -> Result<(), KinematicsError> {
        self.machine.check_command(command)
    }

    fn check_pose(&self, pose: &Pose<M>) -> Result<(), KinematicsError> {
        self.machine.check_pose(&self.frame.to_machine(pose))
    }

    fn inverse(&self, pose: &Pose<M>) -> Result<Command<N>, KinematicsError> {
        self.machine.inverse(&self.frame.to_machine(pose))
    }

    fn inverse_with(
        &self,
        pose: &Pose<M>,
        options: pkcal_core::NewtonOptions,
    ) -> Result<Command<N>, KinematicsError> {
        self.machine.inverse_with(&self.frame.to_machine(pose), options)
    }
}

impl<K: FrameKind<N, M>, const N: usize, const M: usize> Kind<N, M> for Framed<K> {
    const INFO: &'static KindInfo = K::FRAMED_INFO;

    fn default_machine() -> Self {
        Self {
            machine: K::default_machine(),
            frame: RigidFrame::default(),
        }
    }

    fn geometry_values(&self) -> GeometryValues {
        self.machine.geometry_values()
    }

    fn from_values(geometry: &[Vec<f64>], params: &[f64]) -> Result<Self, InvalidModel> {
        check_param_count(Self::INFO, params)?;
        let own = K::INFO.params.len();
        let machine = K::from_values(geometry, &params[..own])?;
        framed(machine, &params[own..])
    }

    fn pose_bounds(&self) -> [[f64; 2]; M] {
        self.machine.pose_bounds()
    }

    fn pose_error(&self, a: &Pose<M>, b: &Pose<M>) -> Pose<M> {
        self.machine.pose_error(a, b)
    }

    fn try_with_params(&self, params: &[f64]) -> Result<Self, InvalidModel> {
        check_param_count(Self::INFO, params)?;
        let own = K::INFO.params.len();
        framed(self.machine.try_with_params(&params[..own])?, &params[own..])
    }
}

/// `machine` in the frame of parameters `frame` (six finite numbers).
fn framed<K>(machine: K, frame: &[f64]) -> Result<Framed<K>, InvalidModel> {
    if let Some((k, v)) = frame.iter().enumerate().find(|(_, v)| !v.is_finite()) {
        return Err(InvalidModel {
            key: FRAME_PARAMS[k.min(5)],
            value: *v,
            reason: "a frame parameter must be finite".to_owned(),
        });
    }
    Ok(Framed {
        machine,
        frame: RigidFrame::from_params(frame),
    })
}

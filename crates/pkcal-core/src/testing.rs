//! The conformance suite every registered mechanism kind passes (feature `testing`).
//!
//! One call, [`conformance`], runs all the checks on a kind's default machine and on random
//! real machines drawn from its parameters' typical errors: ideal IK/FK round trips, the
//! real model at zero errors equal to the ideal one, Jacobians and the parameter Jacobian
//! against central differences, real IK round trips, limits that refuse and name themselves,
//! the machine-file values round trip, and the batch kernels equal to the scalar calls bit
//! for bit (first failure included). A failed check panics with what and where, as a
//! test should.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::{DMatrix, SVector};

use crate::kind::Kind;
use crate::{Command, KinematicsError, Pose};

/// A small deterministic generator (SplitMix64): the core takes no `rand` dependency, and
/// the suite needs only reproducible uniform draws.
#[derive(Debug, Clone)]
pub struct SplitMix(u64);

impl SplitMix {
    /// A generator from a seed.
    #[must_use]
    pub fn new(seed: u64) -> Self {
        Self(seed)
    }

    /// A uniform draw in [0, 1).
    pub fn unit(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        // The top 53 bits, exactly representable.
        #[allow(clippy::cast_precision_loss)]
        let top = (z >> 11) as f64;
        top / (1u64 << 53) as f64
    }

    /// A uniform draw in [lo, hi).
    pub fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.unit()
    }
}

/// A real machine: the kind's default with every parameter uniform in ±`scale` × its
/// typical error.
///
/// # Panics
/// When the kind refuses the draw (its typical errors must always give a valid machine).
#[must_use]
pub fn random_machine<K: Kind<N, M>, const N: usize, const M: usize>(rng: &mut SplitMix, scale: f64) -> K {
    let params: Vec<f64> = K::INFO
        .params
        .iter()
        .map(|p| scale * p.typical * rng.range(-1.0, 1.0))
        .collect();
    K::default_machine()
        .try_with_params(&params)
        .unwrap_or_else(|e| panic!("{}: a typical draw is refused: {e}", K::INFO.name))
}

/// Up to `count` admissible poses of `machine`, drawn uniformly in its pose bounds: poses
/// that the nominal workspace and the ideal command limits accept.
pub fn admissible_poses<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    rng: &mut SplitMix,
    count: usize,
) -> Vec<Pose<M>> {
    let bounds = machine.pose_bounds();
    let mut poses = Vec::with_capacity(count);
    for _ in 0..count * 200 {
        let pose = Pose::<M>::from_fn(|i, _| rng.range(bounds[i][0], bounds[i][1]));
        let command = machine.ideal_inverse(&pose);
        if machine.check_pose(&pose).is_ok() && command.is_ok_and(|q| machine.check_command(&q).is_ok()) {
            poses.push(pose);
            if poses.len() == count {
                break;
            }
        }
    }
    poses
}

/// Runs every check on the kind `K`, with `seed` for the random draws.
///
/// # Panics
/// On the first check that fails, with the kind, the check and the numbers.
pub fn conformance<K: Kind<N, M>, const N: usize, const M: usize>(seed: u64) {
    let mut rng = SplitMix::new(seed);
    let nominal = K::default_machine();
    let poses = admissible_poses(&nominal, &mut rng, 50);
    let name = K::INFO.name;
    assert!(
        poses.len() == 50,
        "{name}: only {} admissible poses in 10,000 draws from its bounds",
        poses.len()
    );
    describes_itself(&nominal);
    for pose in &poses {
        ideal_round_trip(&nominal, pose);
        zero_errors_are_ideal(&nominal, pose);
    }
    for _ in 0..5 {
        let real: K = random_machine(&mut rng, 1.0);
        values_round_trip(&real);
        batches_equal_scalar(&real, &poses);
        for pose in poses.iter().take(10) {
            real_round_trip(&real, pose);
            jacobians_match_differences(&real, pose);
        }
    }
    batches_equal_scalar(&nominal, &poses);
    limits_name_themselves(&nominal);
}

/// The batch kernels against the scalar calls, bit for bit: the forward kinematics at the
/// ideal commands of `poses`, then with a command no machine reaches in the middle (the
/// same first failure), and the ideal inverse kinematics at `poses`.
fn batches_equal_scalar<K: Kind<N, M>, const N: usize, const M: usize>(m: &K, poses: &[Pose<M>]) {
    let name = K::INFO.name;
    let mut commands: Vec<Command<N>> = poses.iter().filter_map(|p| m.ideal_inverse(p).ok()).collect();
    crate::batch::assert_forward_batches_equal_scalar(m, &commands, name);
    commands.insert(commands.len() / 2, Command::<N>::from_element(1e6));
    crate::batch::assert_forward_batches_equal_scalar(m, &commands, name);
    let columns: [Vec<f64>; M] = core::array::from_fn(|k| poses.iter().map(|p| p[k]).collect());
    let mut out: [Vec<f64>; N] = core::array::from_fn(|_| vec![0.0; poses.len()]);
    let result = crate::batch::ideal_inverse(
        m,
        core::array::from_fn(|k| columns[k].as_slice()),
        out.each_mut().map(Vec::as_mut_slice),
    );
    for (i, pose) in poses.iter().enumerate() {
        let scalar = m.ideal_inverse(pose).map(|q| q.map(f64::to_bits));
        let batch = result
            .as_ref()
            .map(|()| SVector::<u64, N>::from_fn(|k, _| out[k][i].to_bits()));
        let same = match (&scalar, &batch) {
            (Ok(a), Ok(b)) => a == b,
            (Err(_), Err(e)) => e.index == i,
            _ => false,
        };
        assert!(
            same,
            "{name}: batch ideal inverse at pose {i} differs from the scalar call"
        );
        if scalar.is_err() {
            break;
        }
    }
}

fn describes_itself<K: Kind<N, M>, const N: usize, const M: usize>(m: &K) {
    let info = K::INFO;
    assert_eq!(info.command_axes.len(), N, "{}: command axes", info.name);
    assert_eq!(info.pose_axes.len(), M, "{}: pose axes", info.name);
    let names: Vec<_> = info.params.iter().map(|p| p.name).collect();
    assert_eq!(
        m.param_names(),
        names.as_slice(),
        "{}: param_names and INFO.params differ",
        info.name
    );
    assert!(
        m.is_nominal(),
        "{}: the default machine must be nominal",
        info.name
    );
}

fn values_round_trip<K: Kind<N, M>, const N: usize, const M: usize>(m: &K) {
    let back =
        K::from_values(&m.geometry_values(), &m.params()).unwrap_or_else(|e| panic!("{}: {e}", K::INFO.name));
    assert_eq!(back.params(), m.params(), "{}: values round trip", K::INFO.name);
    assert_eq!(
        back.geometry_values(),
        m.geometry_values(),
        "{}: values round trip",
        K::INFO.name
    );
}

/// The scale of a pose: its largest coordinate, at least 1.
fn scale<const M: usize>(p: &SVector<f64, M>) -> f64 {
    p.amax().max(1.0)
}

fn ideal_round_trip<K: Kind<N, M>, const N: usize, const M: usize>(m: &K, pose: &Pose<M>) {
    let q = m
        .ideal_inverse(pose)
        .unwrap_or_else(|e| panic!("{}: IK at {pose:?}: {e}", K::INFO.name));
    let back = m
        .ideal_forward(&q)
        .unwrap_or_else(|e| panic!("{}: FK at {q:?}: {e}", K::INFO.name));
    let err = m.pose_error(&back, pose).amax();
    assert!(
        err <= 1e-9 * scale(pose),
        "{}: ideal FK(IK(p)) − p = {err:e} at {pose:?}",
        K::INFO.name
    );
}

fn zero_errors_are_ideal<K: Kind<N, M>, const N: usize, const M: usize>(m: &K, pose: &Pose<M>) {
    let q = m
        .ideal_inverse(pose)
        .unwrap_or_else(|e| panic!("{}: {e}", K::INFO.name));
    let (ideal, real) = (m.ideal_forward(&q), m.forward(&q));
    let (Ok(ideal), Ok(real)) = (ideal, real) else {
        panic!("{}: FK fails at {q:?}", K::INFO.name);
    };
    let err = m.pose_error(&real, &ideal).amax();
    assert!(
        err <= 1e-12 * scale(pose),
        "{}: real FK at zero errors differs from the ideal by {err:e}",
        K::INFO.name
    );
}

fn real_round_trip<K: Kind<N, M>, const N: usize, const M: usize>(m: &K, pose: &Pose<M>) {
    let q = m
        .inverse(pose)
        .unwrap_or_else(|e| panic!("{}: real IK at {pose:?}: {e}", K::INFO.name));
    let back = m
        .forward(&q)
        .unwrap_or_else(|e| panic!("{}: real FK at {q:?}: {e}", K::INFO.name));
    let err = m.pose_error(&back, pose).amax();
    assert!(
        err <= 1e-9 * scale(pose),
        "{}: real FK(IK(p)) − p = {err:e} at {pose:?}",
        K::INFO.name
    );
}

/// Central differences of `f` at `x` along each of its coordinates, step `h[j]`.
fn differences<const M: usize>(
    x: &[f64],
    h: &[f64],
    mut f: impl FnMut(&[f64]) -> Result<Pose<M>, KinematicsError>,
) -> Option<DMatrix<f64>> {
    let mut jac = DMatrix::zeros(M, x.len());
    for j in 0..x.len() {
        let (mut plus, mut minus) = (x.to_vec(), x.to_vec());
        plus[j] += h[j];
        minus[j] -= h[j];
        let column = (f(&plus).ok()? - f(&minus).ok()?) / (2.0 * h[j]);
        jac.set_column(j, &column);
    }
    Some(jac)
}

fn assert_close(what: &str, analytic: &DMatrix<f64>, numeric: &DMatrix<f64>, name: &str) {
    let err = (analytic - numeric).amax();
    let size = analytic.amax().max(1.0);
    assert!(
        err <= 1e-6 * size,
        "{name}: {what} differs from central differences by {err:e} (size {size:e})\nanalytic {analytic}\nnumeric {numeric}"
    );
}

fn jacobians_match_differences<K: Kind<N, M>, const N: usize, const M: usize>(m: &K, pose: &Pose<M>) {
    let name = K::INFO.name;
    let Ok(q) = m.inverse(pose) else { return };
    let fk = |c: &[f64]| m.forward(&SVector::<f64, N>::from_column_slice(c));
    let ideal = |c: &[f64]| m.ideal_forward(&SVector::<f64, N>::from_column_slice(c));
    let h = vec![1e-5 * scale(&q); N];
    let analytic = |j: Result<nalgebra::SMatrix<f64, M, N>, KinematicsError>| {
        DMatrix::from_column_slice(
            M,
            N,
            j.unwrap_or_else(|e| panic!("{name}: Jacobian: {e}")).as_slice(),
        )
    };
    if let Some(numeric) = differences(q.as_slice(), &h, fk) {
        assert_close("∂pose/∂command", &analytic(m.jacobian(&q)), &numeric, name);
    }
    if let Some(numeric) = differences(q.as_slice(), &h, ideal) {
        assert_close(
            "ideal ∂pose/∂command",
            &analytic(m.ideal_jacobian(&q)),
            &numeric,
            name,
        );
    }
    let steps: Vec<f64> = K::INFO.params.iter().map(|p| 1e-3 * p.typical).collect();
    let by_params = |p: &[f64]| {
        m.try_with_params(p)
            .map_err(|_| KinematicsError::Domain {
                what: "params",
                value: 0.0,
            })?
            .forward(&q)
    };
    if let Some(numeric) = differences(&m.params(), &steps, by_params) {
        let analytic = m
            .param_jacobian(&q)
            .unwrap_or_else(|e| panic!("{name}: parameter Jacobian: {e}"));
        assert_close("∂pose/∂parameters", &analytic, &numeric, name);
    }
}

fn limits_name_themselves<K: Kind<N, M>, const N: usize, const M: usize>(m: &K) {
    let name = K::INFO.name;
    let bounds = m.pose_bounds();
    for axis in 0..M {
        let centre = Pose::<M>::from_fn(|i, _| 0.5 * (bounds[i][0] + bounds[i][1]));
        let mut far = centre;
        far[axis] = bounds[axis][1] + 10.0 * (bounds[axis][1] - bounds[axis][0]).max(1.0);
        match m.check_pose(&far) {
            Err(KinematicsError::OutsideWorkspace(v)) => {
                assert!(!v.limit.name().is_empty(), "{name}: unnamed limit")
            }
            other => panic!(
                "{name}: a pose far beyond axis {axis}'s bounds ({far:?}) is not refused by a named limit: {other:?}"
            ),
        }
        let mut nan = centre;
        nan[axis] = f64::NAN;
        assert!(
            m.check_pose(&nan).is_err(),
            "{name}: a NaN pose coordinate is accepted"
        );
    }
    let nan = SVector::<f64, N>::from_element(f64::NAN);
    assert!(
        m.check_command(&nan).is_err(),
        "{name}: a NaN command is accepted"
    );
}

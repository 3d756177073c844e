//! A warped bed under a probing delta (issue 13): the scenario's `[bed]` table. The bed is
//! the plane of the probes' commanded height (the mean nominal z of the measured poses:
//! the layer of a `grid = [7, 7]` plan) bent by a smooth random surface (six plane waves of wavelength
//! 120–400 mm, seeded random direction and phase, N(0, 1) amplitudes), scaled to
//! `warp_rms_um` (the rms of a sum of waves of distinct wave vectors over a large area,
//! √(Σ aᵢ²/2)). A probe touches the bed: it reads the truth's z minus the warp at the
//! truth's XY. After the fit, the bed error is |nozzle z − bed| where the bed's plane is
//! commanded through the fitted model, on a 21 × 21 lattice over the plan's XY (shrunk to
//! 90 %) inside the workspace, without a mesh and with a Klipper bed mesh of the probe residuals (the
//! model's z at each probe minus the z read, at the probe's commanded XY), interpolated
//! (`pkcal_firmware::grid_mesh`, Klipper's own) and smoothed (`pkcal_firmware::smooth_mesh`,
//! the default of `pkcal export klipper --bed-mesh`), both evaluated as Klipper's ZMesh.

use pkcal_core::{Command, Kind, Pose};
use pkcal_firmware::{MeshProbe, ZMesh, grid_mesh, smooth_mesh};
use serde::Serialize;

/// The warped bed of a scenario.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BedWarp {
    /// The bed's rms height, µm (0: flat).
    pub warp_rms_um: f64,
    /// Seed of the waves.
    pub seed: u64,
}

/// The bed error after the fit, µm: `[max, rms]` over `points`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BedResult {
    /// Bed points held out (the lattice inside the workspace).
    pub points: usize,
    /// After the fit alone.
    pub fit: [f64; 2],
    /// After the fit and the interpolated mesh (`None`: the probes are not a mesh grid).
    pub interpolated_mesh: Option<[f64; 2]>,
    /// After the fit and the GCV-smoothed mesh.
    pub smoothed_mesh: Option<[f64; 2]>,
    /// Why no mesh was made, if none was.
    pub mesh_failure: Option<String>,
}

/// The bed's waves: `[kx, ky, phase, amplitude]` (rad/mm, rad, mm).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Warp(Vec<[f64; 4]>);

/// SplitMix64's next value in [0, 1).
fn uniform(state: &mut u64) -> f64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

impl Warp {
    pub(crate) fn new(bed: &BedWarp) -> Self {
        let tau = core::f64::consts::TAU;
        let mut s = bed.seed;
        let mut modes: Vec<[f64; 4]> = (0..6)
            .map(|_| {
                let k = tau / (120.0 + 280.0 * uniform(&mut s));
                let dir = tau * uniform(&mut s);
                let phase = tau * uniform(&mut s);
                let (u, v) = (uniform(&mut s).max(1e-300), uniform(&mut s));
                let a = (-2.0 * u.ln()).sqrt() * (tau * v).cos();
                [k * dir.cos(), k * dir.sin(), phase, a]
            })
            .collect();
        let rms = (modes.iter().map(|m| m[3] * m[3] / 2.0).sum::<f64>()).sqrt();
        let scale = if rms > 0.0 {
            bed.warp_rms_um * 1e-3 / rms
        } else {
            0.0
        };
        modes.iter_mut().for_each(|m| m[3] *= scale);
        Self(modes)
    }

    /// The bed's height at (x, y), mm.
    pub(crate) fn z(&self, x: f64, y: f64) -> f64 {
        self.0
            .iter()
            .map(|[kx, ky, phase, a]| a * (kx * x + ky * y + phase).cos())
            .sum()
    }

    /// What a probe reads at the true pose: its z above the bed.
    pub(crate) fn relative<const M: usize>(&self, truth: Pose<M>) -> Pose<M> {
        let mut p = truth;
        if M >= 3 {
            p[2] -= self.z(truth[0], truth[1]);
        }
        p
    }
}

/// (max, rms) of `errors` mm, in µm.
fn max_rms(errors: &[f64]) -> [f64; 2] {
    let max = errors.iter().fold(0.0_f64, |a, b| a.max(b.abs()));
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len().max(1) as f64).sqrt();
    [max * 1e3, rms * 1e3]
}

/// The probes as mesh probes: commanded XY (the nominal's), the model's z minus the z read.
fn mesh_probes<K: Kind<N, M>, const N: usize, const M: usize>(
    nominal: &K,
    model: &K,
    data: &[(Command<N>, Pose<M>)],
) -> Option<Vec<MeshProbe>> {
    data.iter()
        .enumerate()
        .map(|(k, (q, read))| {
            let at = nominal.forward(q).ok()?;
            let z = model.forward(q).ok()?[2];
            Some(MeshProbe {
                x: at[0],
                y: at[1],
                z: z - read[2],
                line: k + 1,
            })
        })
        .collect()
}

/// The bed error where `model` (with `mesh` added to z) is told the bed's plane (z of
/// `points`) at each of `points`.
fn errors<K: Kind<N, M>, const N: usize, const M: usize>(
    (real, model): (&K, &K),
    warp: &Warp,
    points: &[Pose<M>],
    mesh: Option<&ZMesh>,
) -> Vec<f64> {
    points
        .iter()
        .filter_map(|p| {
            let mut target = *p;
            target[2] += mesh.map_or(0.0, |m| m.z_at(p[0], p[1]));
            let q = model.inverse(&target).ok()?;
            let t = real.forward(&q).ok()?;
            Some(t[2] - p[2] - warp.z(t[0], t[1]))
        })
        .collect()
}

/// The bed report of a fitted `model` from the probe `data`, over the lattice of `region`
/// at the probes' mean height (the points `keep` admits); `None` for a kind with fewer than
/// 3 pose axes or no probe.
pub(crate) fn report<K: Kind<N, M>, const N: usize, const M: usize>(
    warp: &Warp,
    (real, nominal, model): (&K, &K, &K),
    data: &[(Command<N>, Pose<M>)],
    (region, keep): (&[[f64; 2]; M], impl Fn(&Pose<M>) -> bool),
) -> Option<BedResult> {
    if M < 3 || data.is_empty() {
        return None;
    }
    let heights: Option<Vec<f64>> = data
        .iter()
        .map(|(q, _)| nominal.forward(q).ok().map(|p| p[2]))
        .collect();
    let height = heights?.iter().sum::<f64>() / data.len() as f64;
    let points: Vec<Pose<M>> = lattice(region, height).into_iter().filter(|p| keep(p)).collect();
    let points = &points[..];
    let fit = max_rms(&errors((real, model), warp, points, None));
    let probes = mesh_probes(nominal, model, data);
    let meshes = probes
        .ok_or_else(|| "a probe outside the model's reach".to_owned())
        .and_then(|p| {
            let interpolated = grid_mesh(&p, 1e-3).and_then(|m| ZMesh::new(&m));
            let smoothed = smooth_mesh(&p, 1e-3).and_then(|m| ZMesh::new(&m.mesh));
            interpolated
                .and_then(|i| smoothed.map(|s| (i, s)))
                .map_err(|e| e.to_string())
        });
    let (interpolated_mesh, smoothed_mesh, mesh_failure) = match meshes {
        Ok((i, s)) => (
            Some(max_rms(&errors((real, model), warp, points, Some(&i)))),
            Some(max_rms(&errors((real, model), warp, points, Some(&s)))),
            None,
        ),
        Err(e) => (None, None, Some(format!("no bed mesh: {e}"))),
    };
    Some(BedResult {
        points: points.len(),
        fit,
        interpolated_mesh,
        smoothed_mesh,
        mesh_failure,
    })
}

/// The bed lattice: 21 × 21 poses over `region`'s x and y at z = `height` mm (further axes
/// at the region's centre).
fn lattice<const M: usize>(region: &[[f64; 2]; M], height: f64) -> Vec<Pose<M>> {
    let at = |[lo, hi]: [f64; 2], i: usize| lo + (hi - lo) * i as f64 / 20.0;
    (0..21 * 21)
        .map(|k| {
            Pose::<M>::from_fn(|d, _| match d {
                0 => at(region[0], k % 21),
                1 => at(region[1], k / 21),
                2 => height,
                _ => 0.5 * (region[d][0] + region[d][1]),
            })
        })
        .collect()
}

//! The warped bed (issue 13): a smooth random surface of 25 µm rms over the print disc
//! under every probe, the fit from a 7×7 probe grid, then Klipper's bed mesh from the
//! probe residuals (pkcal-firmware's `grid_mesh`, evaluated as Klipper's ZMesh does),
//! and the bed error left where the nozzle is told z = 0 (Klipper adds the mesh height to
//! every commanded z), held out over the print disc.

use pkcal_calib::ident::{IdentOptions, Observation, identify};
use pkcal_core::testing::SplitMix;
use pkcal_core::{Command, Kind, LinearDelta, Mechanism, Pose};
use pkcal_firmware::{MeshProbe, ZMesh, grid_mesh, smooth_mesh};

use super::{
    CALIBRATE_RADIUS, PRINTERS, PROBE_SIGMA, draw, grid, klipper_options, median, normal, pkcal_options,
    square_grid, volume_poses,
};

/// The bed's rms over the print disc, mm.
const WARP_RMS: f64 = 0.025;

/// A smooth random bed: six plane waves of wavelength 120–400 mm, random direction,
/// phase and N(0, 1) amplitude, scaled to [`WARP_RMS`] over the held-out disc points.
pub(super) struct Warp {
    modes: Vec<[f64; 4]>,
}

impl Warp {
    pub(super) fn draw(rng: &mut SplitMix) -> Self {
        let tau = core::f64::consts::TAU;
        let modes = (0..6)
            .map(|_| {
                let k = tau / rng.range(120.0, 400.0);
                let dir = rng.range(0.0, tau);
                [k * dir.cos(), k * dir.sin(), rng.range(0.0, tau), normal(rng)]
            })
            .collect();
        let mut warp = Self { modes };
        let disc = bed_points();
        let rms = (disc.iter().map(|&(x, y)| warp.z(x, y).powi(2)).sum::<f64>() / disc.len() as f64).sqrt();
        for m in &mut warp.modes {
            m[3] *= WARP_RMS / rms;
        }
        warp
    }

    /// The bed's height at (x, y), mm.
    pub(super) fn z(&self, x: f64, y: f64) -> f64 {
        self.modes
            .iter()
            .map(|[kx, ky, phase, a]| a * (kx * x + ky * y + phase).cos())
            .sum()
    }
}

/// The held-out disc at z = 0: the study's rings.
fn bed_points() -> Vec<(f64, f64)> {
    volume_poses(&LinearDelta::default_machine())
        .iter()
        .filter(|p| p.z == 0.0)
        .map(|p| (p.x, p.y))
        .collect()
}

/// The command at which a probe at nominal (x, y) touches the truth's warped bed.
fn trigger(truth: &LinearDelta, warp: &Warp, x: f64, y: f64) -> Command<3> {
    let nominal = truth.to_nominal();
    let at = |z: f64| {
        nominal
            .ideal_inverse(&Pose::<3>::new(x, y, z))
            .expect("probe point")
    };
    let mut z = 0.0;
    for _ in 0..8 {
        let p = truth.forward(&at(z)).expect("truth");
        z += warp.z(p.x, p.y) - p.z;
    }
    at(z)
}

/// Klipper's round-bed mesh points (`round_probe_count` 7): the 7×7 grid over the square
/// around the disc of `radius`, the points inside the disc.
pub(super) fn round_grid(n: usize, radius: f64) -> Vec<(f64, f64)> {
    let g = grid(n, radius);
    g.iter()
        .flat_map(|&x| g.iter().map(move |&y| (x, y)))
        .filter(|(x, y)| x * x + y * y <= radius * radius * (1.0 + 1e-9))
        .collect()
}

/// Probes on the warped bed: measured z = 0 + noise (the probe says "bed").
fn probes(
    truth: &LinearDelta,
    warp: &Warp,
    points: &[(f64, f64)],
    rng: &mut SplitMix,
) -> Vec<Observation<3, 3>> {
    points
        .iter()
        .map(|&(x, y)| {
            let measured = Pose::<3>::new(0.0, 0.0, PROBE_SIGMA * normal(rng));
            Observation::partial_pose(trigger(truth, warp, x, y), measured, &[2], PROBE_SIGMA)
        })
        .collect()
}

/// The mesh from the probe residuals after `model`: at each commanded grid point, the
/// model's z at the trigger minus the measured z; interpolated (Klipper's) or, if
/// `smoothed`, pkcal's GCV-smoothed surface of them.
fn mesh(model: &LinearDelta, points: &[(f64, f64)], data: &[Observation<3, 3>], smoothed: bool) -> ZMesh {
    let probes: Vec<MeshProbe> = points
        .iter()
        .zip(data)
        .enumerate()
        .filter_map(|(k, (&(x, y), o))| {
            let Observation::Pose {
                command, measured, ..
            } = o
            else {
                return None;
            };
            let z = model.forward(command).expect("model")[2] - measured[2];
            Some(MeshProbe { x, y, z, line: k + 2 })
        })
        .collect();
    let grid = if smoothed {
        smooth_mesh(&probes, 1e-6).expect("a grid").mesh
    } else {
        grid_mesh(&probes, 1e-6).expect("a grid")
    };
    ZMesh::new(&grid).expect("7×7")
}

/// (max, rms) µm of the bed error where `model` (with `mesh` added to z, if any) is told
/// z = 0: the nozzle's height above the warped bed.
fn bed_error(model: &LinearDelta, truth: &LinearDelta, warp: &Warp, mesh: Option<&ZMesh>) -> [f64; 2] {
    let errors: Vec<f64> = bed_points()
        .iter()
        .map(|&(x, y)| {
            let z = mesh.map_or(0.0, |m| m.z_at(x, y));
            let q = model.inverse(&Pose::<3>::new(x, y, z)).expect("model IK");
            let p = truth.forward(&q).expect("truth");
            (p.z - warp.z(p.x, p.y)).abs()
        })
        .collect();
    let max = errors.iter().fold(0.0_f64, |a, b| a.max(*b));
    let rms = (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt();
    [max * 1e3, rms * 1e3]
}

/// Medians over the printers: [bed max, bed rms] without a mesh, with the interpolating
/// mesh and with the smoothed mesh, for Klipper's fit and pkcal's: `[klipper, klipper +
/// mesh, klipper + smoothed mesh, pkcal, pkcal + mesh, pkcal + smoothed mesh]`.
pub(super) fn study(points: &[(f64, f64)]) -> [[f64; 2]; 6] {
    let nominal = LinearDelta::default_machine();
    let mut all = vec![Vec::new(); 12];
    for seed in 0..PRINTERS {
        let mut rng = SplitMix::new(9000 + seed);
        let truth = draw(&mut rng);
        let warp = Warp::draw(&mut rng);
        let data = probes(&truth, &warp, points, &mut rng);
        let fit = |options: &IdentOptions| identify(&nominal, &data, options).expect("fit").machine;
        let (k, p) = (fit(&klipper_options(false)), fit(&pkcal_options(&nominal, &data)));
        let rows = [&k, &p].map(|m| {
            [
                bed_error(m, &truth, &warp, None),
                bed_error(m, &truth, &warp, Some(&mesh(m, points, &data, false))),
                bed_error(m, &truth, &warp, Some(&mesh(m, points, &data, true))),
            ]
        });
        for (i, v) in rows.iter().flatten().flatten().enumerate() {
            all[i].push(*v);
        }
    }
    core::array::from_fn(|r| core::array::from_fn(|c| median(all[2 * r + c].clone())))
}

pub(super) fn print(name: &str, s: &[[f64; 2]; 6]) {
    for (fit, r) in [("Klipper", &s[..3]), ("pkcal", &s[3..])] {
        eprintln!(
            "{name:<24} {fit:<8} bed max/rms µm, medians of {PRINTERS}: fit {:5.1}/{:5.1}, + mesh {:5.1}/{:5.1}, + smoothed mesh {:5.1}/{:5.1}",
            r[0][0], r[0][1], r[1][0], r[1][1], r[2][0], r[2][1]
        );
    }
}

/// The square 7×7 grid inscribed in the disc (the study's calibration grid).
pub(super) fn square() -> Vec<(f64, f64)> {
    square_grid(7)
}

/// Klipper's round 7×7 mesh over the print disc.
pub(super) fn round() -> Vec<(f64, f64)> {
    round_grid(7, CALIBRATE_RADIUS)
}

/// The issue: with a warped bed (25 µm rms), the bed mesh on top of the fit leaves
/// ≤ 40 µm max and ≤ 10.5 µm rms on a 7×7 grid, where Klipper's fit leaves ~54 / 14.
/// Measured (medians of 24, bed over the whole print disc), fit + interpolated mesh →
/// fit + smoothed mesh (`smooth_mesh`, GCV): on Klipper's round 7×7 mesh over the disc,
/// Klipper 39.4 / 10.9 → 26.7 / 8.9 and pkcal 39.6 / 10.9 → 27.2 / 8.8 (the aim
/// reached by the smoothed mesh); on the square 7×7 grid inscribed in the disc, Klipper
/// 54.1 / 13.0 → 47.8 / 12.3 and pkcal 54.2 / 13.0 → 48.2 / 12.3 (the mesh is clamped
/// beyond the probed square, where most of the error is: inside the square the interpolated
/// mesh leaves 21.7 / 7.8). pkcal equals Klipper here because from heights at one level it
/// holds tilt, scale and arms (`data_locks`); freeing all 21 under their priors gives
/// 42.5 / 10.9 with the interpolated mesh on the square grid (38.8 / 11.0 without it) at the
/// cost of the XYZ error the issue warns of.
#[test]
fn warped_bed_with_mesh() {
    let round = study(&round());
    print("warped, round 7x7 mesh", &round);
    let square = study(&square());
    print("warped, square 7x7", &square);
    let [_, _, _, _, mesh, smoothed] = round;
    assert!(
        smoothed[0] <= 40.0 && smoothed[1] <= 10.5,
        "round mesh: pkcal + smoothed mesh bed max/rms {:.1} / {:.1} µm",
        smoothed[0],
        smoothed[1]
    );
    assert!(
        mesh[0] <= 40.0,
        "round mesh: pkcal + mesh bed max {:.1} µm",
        mesh[0]
    );
    for (name, s) in [("round", round), ("square", square)] {
        let [
            klipper,
            klipper_mesh,
            klipper_smoothed,
            pkcal,
            pkcal_mesh,
            pkcal_smoothed,
        ] = s;
        for k in 0..2 {
            assert!(
                pkcal_mesh[k] <= 1.05 * klipper_mesh[k],
                "{name}: pkcal + mesh {:.1} µm against Klipper + mesh {:.1}",
                pkcal_mesh[k],
                klipper_mesh[k]
            );
        }
        assert!(
            pkcal_smoothed[1] < pkcal_mesh[1] && klipper_smoothed[1] < klipper_mesh[1],
            "{name}: the smoothed mesh must beat the interpolating one held out: {s:?}"
        );
        assert!(
            pkcal_mesh[1] < 0.8 * pkcal[1] && klipper_mesh[1] < 0.8 * klipper[1],
            "{name}: the mesh must take the warp's rms down: {s:?}"
        );
    }
}

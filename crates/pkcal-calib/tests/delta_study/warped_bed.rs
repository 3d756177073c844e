//! The warped bed (issue 13): a smooth random surface of 25 µm rms over the print disc
//! under every probe, the fit from a 7×7 probe grid, then Klipper's bed mesh from the
//! probe residuals (pkcal-firmware's `grid_mesh` or `smooth_mesh`, clamped at the probes'
//! edge or continued over the disc by `extend_mesh`, evaluated as Klipper's ZMesh does),
//! and the bed error left where the nozzle is told z = 0 (Klipper adds the mesh height to
//! every commanded z), held out over the whole print disc, with the band of the disc outside
//! the probes' rectangle reported apart.

use pkcal_calib::ident::{IdentOptions, Observation, identify};
use pkcal_core::testing::SplitMix;
use pkcal_core::{Command, Kind, LinearDelta, Mechanism, Pose};
use pkcal_firmware::{BedMesh, Continuation, Cover, MeshProbe, ZMesh, extend_mesh, grid_mesh, smooth_mesh};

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

/// The probe residuals after `model` as mesh probes: at each commanded grid point, the
/// model's z at the trigger minus the measured z.
fn residuals(model: &LinearDelta, points: &[(f64, f64)], data: &[Observation<3, 3>]) -> Vec<MeshProbe> {
    points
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
        .collect()
}

/// The data without probe noise: the same triggers, measured z = 0.
fn noise_free(data: &[Observation<3, 3>]) -> Vec<Observation<3, 3>> {
    data.iter()
        .filter_map(|o| match o {
            Observation::Pose { command, .. } => Some(Observation::partial_pose(
                *command,
                Pose::<3>::new(0.0, 0.0, 0.0),
                &[2],
                PROBE_SIGMA,
            )),
            _ => None,
        })
        .collect()
}

/// The meshes of the study: how the nodes are made, and whether and how the mesh is
/// continued over the print disc's bounding square (`extend_mesh`).
#[derive(Clone, Copy)]
enum Mesh {
    /// Through every probe (Klipper's own), clamped at the probes' edge.
    Interpolated,
    /// GCV-smoothed, clamped at the probes' edge.
    Smoothed,
    /// Nodes through every probe or smoothed, continued over the disc.
    Continued { smoothed: bool, how: Continuation },
}

/// The meshes in the study's order (the last: `pkcal export klipper`'s default).
const MESHES: [Mesh; 6] = [
    Mesh::Interpolated,
    Mesh::Smoothed,
    Mesh::Continued {
        smoothed: false,
        how: Continuation::Linear,
    },
    Mesh::Continued {
        smoothed: false,
        how: Continuation::Quadratic,
    },
    Mesh::Continued {
        smoothed: true,
        how: Continuation::Linear,
    },
    Mesh::Continued {
        smoothed: true,
        how: Continuation::Quadratic,
    },
];

/// The rows of [`print`], one per [`MESHES`] after the fit alone.
const ROWS: [&str; 7] = [
    "fit alone",
    "+ interpolated mesh, clamped (Klipper's)",
    "+ smoothed mesh, clamped",
    "+ interpolated mesh, continued linearly",
    "+ interpolated mesh, continued quadratically",
    "+ smoothed mesh, continued linearly",
    "+ smoothed mesh, continued quadratically",
];

/// The Klipper mesh of kind `kind` from mesh probes.
fn mesh(probes: &[MeshProbe], kind: Mesh) -> BedMesh {
    let smooth = |p: &[MeshProbe]| smooth_mesh(p, 1e-6).expect("a grid").mesh;
    let interpolate = |p: &[MeshProbe]| grid_mesh(p, 1e-6).expect("a grid");
    match kind {
        Mesh::Interpolated => interpolate(probes),
        Mesh::Smoothed => smooth(probes),
        Mesh::Continued { smoothed, how } => {
            let grid = if smoothed {
                smooth(probes)
            } else {
                interpolate(probes)
            };
            extend_mesh(&grid, Cover::disc(CALIBRATE_RADIUS), how)
                .expect("within reach")
                .mesh
        }
    }
}

/// The floor: the square grid's mesh continued over the disc, every node (probed or
/// continued) given the exact height to add there, noise-free: what the best possible
/// extrapolation of a noise-free mesh leaves (Klipper's bicubic between the nodes).
fn exact_mesh(model: &LinearDelta, truth: &LinearDelta, warp: &Warp, like: &BedMesh) -> BedMesh {
    let (nx, ny) = (like.points[0].len(), like.points.len());
    let h = [0, 1].map(|a| (like.max[a] - like.min[a]) / ([nx, ny][a] - 1) as f64);
    let points = (0..ny)
        .map(|j| {
            (0..nx)
                .map(|i| {
                    exact_height(
                        model,
                        truth,
                        warp,
                        like.min[0] + h[0] * i as f64,
                        like.min[1] + h[1] * j as f64,
                    )
                })
                .collect()
        })
        .collect();
    BedMesh {
        min: like.min,
        max: like.max,
        points,
    }
}

/// The z to command at (x, y) for the nozzle to touch the warped bed, mm. Beyond the print
/// disc (the corner nodes, out of the printer's reach) the warp itself continues, the fit's
/// part taken at the disc's edge on the same ray.
fn exact_height(model: &LinearDelta, truth: &LinearDelta, warp: &Warp, x: f64, y: f64) -> f64 {
    let r = x.hypot(y);
    if r > CALIBRATE_RADIUS {
        let (xr, yr) = (x * CALIBRATE_RADIUS / r, y * CALIBRATE_RADIUS / r);
        return warp.z(x, y) - warp.z(xr, yr) + exact_height(model, truth, warp, xr, yr);
    }
    let mut z = 0.0;
    for _ in 0..8 {
        let q = model.inverse(&Pose::<3>::new(x, y, z)).expect("model IK");
        let p = truth.forward(&q).expect("truth");
        z += warp.z(p.x, p.y) - p.z;
    }
    z
}

/// The held-out figures, µm: [max and rms over the disc, max over the band of the disc
/// outside the probes' rectangle (0 when there is none), rms inside that rectangle].
type Figures = [f64; 4];

/// The figures where `model` (with `mesh` added to z, if any) is told z = 0: the nozzle's
/// height above the warped bed, the probes' rectangle being ±`half` mm.
fn bed_error(
    model: &LinearDelta,
    truth: &LinearDelta,
    warp: &Warp,
    mesh: Option<&BedMesh>,
    half: f64,
) -> Figures {
    let zmesh = mesh.map(|m| ZMesh::new(m).expect("3×3 at least"));
    let (mut inside, mut band) = (Vec::new(), Vec::new());
    for (x, y) in bed_points() {
        let z = zmesh.as_ref().map_or(0.0, |m| m.z_at(x, y));
        let q = model.inverse(&Pose::<3>::new(x, y, z)).expect("model IK");
        let p = truth.forward(&q).expect("truth");
        let e = (p.z - warp.z(p.x, p.y)).abs() * 1e3;
        if x.abs().max(y.abs()) > half + 1e-9 {
            band.push(e)
        } else {
            inside.push(e)
        }
    }
    let max = |v: &[f64]| v.iter().fold(0.0_f64, |a, b| a.max(*b));
    let rms = |v: &[f64]| (v.iter().map(|e| e * e).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let all: Vec<f64> = inside.iter().chain(&band).copied().collect();
    [max(&all), rms(&all), max(&band), rms(&inside)]
}

/// Medians over the printers, per fit (`[Klipper's, pkcal's]`): the fit alone, then each of
/// [`MESHES`] on top of it; and for pkcal's fit the floors: the interpolated mesh from
/// noise-free probes continued linearly and quadratically (the extrapolation's own error),
/// and the exact continued mesh ([`exact_mesh`]: a perfect extrapolation of a noise-free
/// mesh).
pub(super) struct Study {
    pub(super) fits: [[Figures; 7]; 2],
    pub(super) floors: [Figures; 3],
}

/// One printer's figures, in [`Study`]'s order, flattened.
fn printer(points: &[(f64, f64)], seed: u64) -> Vec<Figures> {
    let nominal = LinearDelta::default_machine();
    let half = points
        .iter()
        .map(|p| p.0.abs().max(p.1.abs()))
        .fold(0.0, f64::max);
    let mut rng = SplitMix::new(seed);
    let truth = draw(&mut rng);
    let warp = Warp::draw(&mut rng);
    let data = probes(&truth, &warp, points, &mut rng);
    let fit = |options: &IdentOptions| identify(&nominal, &data, options).expect("fit").machine;
    let (k, p) = (fit(&klipper_options(false)), fit(&pkcal_options(&nominal, &data)));
    let mut out = Vec::new();
    for m in [&k, &p] {
        let probes = residuals(m, points, &data);
        out.push(bed_error(m, &truth, &warp, None, half));
        for kind in MESHES {
            out.push(bed_error(m, &truth, &warp, Some(&mesh(&probes, kind)), half));
        }
    }
    let clean = residuals(&p, points, &noise_free(&data));
    for how in [Continuation::Linear, Continuation::Quadratic] {
        let m = mesh(&clean, Mesh::Continued { smoothed: false, how });
        out.push(bed_error(&p, &truth, &warp, Some(&m), half));
    }
    let like = mesh(
        &clean,
        Mesh::Continued {
            smoothed: false,
            how: Continuation::Linear,
        },
    );
    out.push(bed_error(
        &p,
        &truth,
        &warp,
        Some(&exact_mesh(&p, &truth, &warp, &like)),
        half,
    ));
    out
}

/// The study on the probe grid `points`: medians over [`PRINTERS`] printers, seeds
/// `first_seed`…
pub(super) fn study(points: &[(f64, f64)], first_seed: u64) -> Study {
    let all: Vec<Vec<Figures>> = (0..PRINTERS).map(|k| printer(points, first_seed + k)).collect();
    let med =
        |r: usize| -> Figures { core::array::from_fn(|c| median(all.iter().map(|p| p[r][c]).collect())) };
    Study {
        fits: [0, 1].map(|f| core::array::from_fn(|m| med(7 * f + m))),
        floors: [med(14), med(15), med(16)],
    }
}

/// Prints the study's medians.
pub(super) fn print(name: &str, s: &Study) {
    let line = |fit: &str, row: &str, f: &Figures| {
        eprintln!(
            "{name:<28} {fit:<8} {row:<52} disc max/rms {:5.1}/{:5.1} µm, band max {:5.1}, inside rms {:5.1}",
            f[0], f[1], f[2], f[3]
        );
    };
    for (fit, rows) in ["Klipper", "pkcal"].iter().zip(&s.fits) {
        for (row, f) in ROWS.iter().zip(rows) {
            line(fit, row, f);
        }
    }
    let floors = [
        "floor: noise-free probes, continued linearly",
        "floor: noise-free probes, continued quadratically",
        "floor: exact nodes, continued",
    ];
    for (row, f) in floors.iter().zip(&s.floors) {
        line("pkcal", row, f);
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
/// Measured (medians of 24, bed over the whole print disc, µm max / rms), pkcal's fit: on
/// Klipper's round 7×7 mesh over the disc, + interpolated mesh 39.6 / 10.9, + smoothed
/// mesh 27.2 / 8.8 (the mesh covers the disc: continuing it changes nothing); on the square
/// 7×7 grid inscribed in the disc (±81.3 mm), + interpolated mesh clamped at the square
/// (Klipper's) 54.2 / 13.0, + smoothed mesh clamped 48.2 / 12.3, + smoothed mesh continued
/// quadratically over the disc (`pkcal export klipper`'s default) 39.8 / 9.5 (on 24 other
/// printers, seeds 19000+: 52.6 / 12.7 → 39.2 / 9.5): the aim met, its max narrowly. The
/// floors: the same mesh from noise-free probes 18.9 / 3.9, every node exact 9.3 / 2.2, so
/// the probe noise carried outwards by the extrapolation, not the extrapolation itself,
/// sets the figure. pkcal equals Klipper here because from heights at one level it holds
/// tilt, scale and arms (`data_locks`).
#[test]
fn warped_bed_with_mesh() {
    let round = study(&round(), 9000);
    print("warped, round 7x7 mesh", &round);
    let held_out = study(&square(), 19000);
    let square = study(&square(), 9000);
    print("warped, square 7x7", &square);
    print("warped, square 7x7, seeds 19000+", &held_out);
    let [_, mesh, smoothed, .., continued] = round.fits[1];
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
    assert_eq!(
        continued, smoothed,
        "the round mesh covers the disc: nothing to continue"
    );
    for (name, s) in [("square", &square), ("square, seeds 19000+", &held_out)] {
        let [_, clamped, smoothed_clamped, .., shipped] = s.fits[1];
        assert!(
            shipped[0] <= 40.0 && shipped[1] <= 10.5,
            "{name}: pkcal + smoothed mesh continued quadratically {:.1} / {:.1} µm (the aim: 40 / 10.5)",
            shipped[0],
            shipped[1]
        );
        assert!(
            shipped[1] < smoothed_clamped[1] && shipped[1] < clamped[1] && shipped[2] < clamped[2],
            "{name}: the continued mesh beats the clamped ones over the disc and in the band"
        );
        let [_, _, exact] = s.floors;
        assert!(
            exact[0] < shipped[0] && exact[1] < shipped[1],
            "{name}: the floor lies below"
        );
    }
    for (name, s) in [("round", &round), ("square", &square)] {
        let [
            [klipper, klipper_mesh, klipper_smoothed, ..],
            [pkcal, pkcal_mesh, pkcal_smoothed, ..],
        ] = s.fits;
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
            "{name}: the smoothed mesh must beat the interpolating one held out"
        );
        assert!(
            pkcal_mesh[1] < 0.8 * pkcal[1] && klipper_mesh[1] < 0.8 * klipper[1],
            "{name}: the mesh must take the warp's rms down"
        );
    }
}

//! Shared by the tests and the bench: machines (the paper's and random ones), maps built
//! the way `pkcal calibrate` builds them (version 1) and version-2 maps of any kind written
//! by the core's writer, and safe wrappers that load through the C ABI.
#![allow(dead_code, unsafe_code)] // each test binary uses its own subset

use pkcal_calib::maps::{Method, Sample, Smoothing, fit_map};
use pkcal_core::field::file::MapFile as V2MapFile;
use pkcal_core::field::{Field, Kernel, Polyharmonic, PolyharmonicData, RegionData, TensorSpline};
use pkcal_core::kind::Kind;
use pkcal_core::{AnyMachine, Geometry, Mechanism, Pose, Scissor, with_machine};
use pkcal_ffi::{PkcalError, PkcalMachine, PkcalMap, PkcalStatus};
use pkcal_io::machine_to_toml;
use pkcal_io::map::MapFile;

pub mod cc;

/// A deterministic generator (SplitMix64) of uniform numbers in [0, 1).
pub struct Rng(pub u64);

impl Rng {
    pub fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    /// Uniform in [a, b).
    pub fn range(&mut self, a: f64, b: f64) -> f64 {
        a + (b - a) * self.next()
    }
}

/// Random error parameters, each up to `scale` × its typical size.
pub fn random_errors(rng: &mut Rng, scale: f64) -> Vec<f64> {
    Scissor::INFO
        .params
        .iter()
        .map(|p| scale * p.typical * rng.range(-1.0, 1.0))
        .collect()
}

/// A random scissor: geometry far from the paper's, random errors.
pub fn random_machine(rng: &mut Rng) -> Scissor {
    let l = rng.range(80.0, 400.0);
    let stroke = [rng.range(-100.0, 50.0), rng.range(2.5 * l, 4.0 * l)];
    let gap = rng.range(0.05, 0.4) * l;
    let angle = rng.range(3.0, 15.0).to_radians();
    let geometry = Geometry::new(l, stroke, gap, angle).expect("a valid random geometry");
    let nominal = Scissor::nominal(geometry);
    nominal.with_params(&random_errors(rng, 3.0))
}

/// `count` poses inside the machine's workspace, drawn in its bounding box.
pub fn workspace_poses(machine: &Scissor, rng: &mut Rng, count: usize) -> Vec<Pose<2>> {
    let [bx, by] = machine.pose_bounds();
    let mut out = Vec::with_capacity(count);
    while out.len() < count {
        let p = Pose::<2>::new(rng.range(bx[0], bx[1]), rng.range(by[0], by[1]));
        if machine.check_pose(&p).is_ok() {
            out.push(p);
        }
    }
    out
}

/// A map of `real` measured on an `nx` × `ny` grid of `model`'s ideal commands over
/// [150, 550] × [200, 400] (paper geometry), fitted as `pkcal calibrate` does, as JSON.
pub fn map_json(model: &Scissor, real: &Scissor, method: Method, nx: usize, ny: usize) -> String {
    let mut samples = Vec::new();
    for j in 0..ny {
        for i in 0..nx {
            let pose = Pose::<2>::new(
                150.0 + 400.0 * i as f64 / (nx - 1) as f64,
                200.0 + 200.0 * j as f64 / (ny - 1) as f64,
            );
            let command = model.ideal_inverse(&pose).expect("inside");
            let measured = real.forward(&command).expect("assembles");
            samples.push((Sample { command, measured }, 1));
        }
    }
    let plain: Vec<Sample> = samples.iter().map(|(s, _)| *s).collect();
    let (field, report) = fit_map(model, &plain, method, Smoothing::Auto).expect("fits");
    MapFile::new(model, &samples, &field, &report, Smoothing::Auto).to_json()
}

/// The machine file of a scissor.
pub fn machine_text(machine: &Scissor) -> String {
    machine_to_toml(machine)
}

/// Loads a machine through the C ABI.
pub fn load_machine(text: &str) -> Result<*mut PkcalMachine, Box<PkcalError>> {
    let mut err = PkcalError::ok();
    // SAFETY: the text is valid for its length; err is a live record.
    let m = unsafe { pkcal_ffi::pkcal_machine_from_toml(text.as_ptr().cast(), text.len(), &mut err) };
    if m.is_null() { Err(Box::new(err)) } else { Ok(m) }
}

/// Loads a map through the C ABI.
pub fn load_map(text: &str, machine: *const PkcalMachine) -> Result<*mut PkcalMap, Box<PkcalError>> {
    let mut err = PkcalError::ok();
    // SAFETY: the text is valid for its length; machine is NULL or live; err is live.
    let m = unsafe { pkcal_ffi::pkcal_map_from_json(text.as_ptr().cast(), text.len(), machine, &mut err) };
    if m.is_null() {
        assert_ne!(err.code, PkcalStatus::Ok);
        Err(Box::new(err))
    } else {
        assert_eq!(err.code, PkcalStatus::Ok);
        Ok(m)
    }
}

/// A field of `M` pose coordinates (1 to 3, else None) over the box `bounds`: a tensor
/// spline with 3 interior knots per axis and random coefficients of up to `amplitude` mm.
pub fn random_field<const M: usize>(
    bounds: [[f64; 2]; M],
    rng: &mut Rng,
    amplitude: f64,
) -> Option<Field<M>> {
    if M > 3 {
        return Some(random_polyharmonic(bounds, rng, amplitude));
    }
    let knots: Vec<Vec<f64>> = bounds
        .iter()
        .map(|[a, b]| {
            let mut k = vec![*a; 4];
            k.extend((1..=3).map(|i| a + (b - a) * f64::from(i) / 4.0));
            k.extend([*b; 4]);
            k
        })
        .collect();
    let count: usize = knots.iter().map(|k| k.len() - 4).product();
    let coefficients = (0..M)
        .map(|_| (0..count).map(|_| amplitude * rng.range(-1.0, 1.0)).collect())
        .collect();
    Some(Field::TensorSpline(
        TensorSpline::new(knots, coefficients).expect("a valid spline"),
    ))
}

/// A random cubic polyharmonic field over `bounds` (for poses of more than 3 coordinates,
/// which have no grid): 40 centres in the box, weights and tail of size `amplitude`.
fn random_polyharmonic<const M: usize>(bounds: [[f64; 2]; M], rng: &mut Rng, amplitude: f64) -> Field<M> {
    let centre: Vec<f64> = bounds.iter().map(|[a, b]| 0.5 * (a + b)).collect();
    let scale = bounds.iter().map(|[a, b]| b - a).fold(0.0, f64::max);
    let axis_scale: Vec<f64> = bounds.iter().map(|[a, b]| (b - a) / scale).collect();
    let points = (0..40)
        .map(|_| (0..M).map(|_| rng.range(-0.5, 0.5)).collect())
        .collect();
    let mut random = |n: usize| -> Vec<Vec<f64>> {
        (0..n)
            .map(|_| (0..M).map(|_| amplitude * rng.range(-1.0, 1.0)).collect())
            .collect()
    };
    let weights = random(40)
        .into_iter()
        .map(|w| w.iter().map(|v| 1e-3 * v).collect())
        .collect();
    let tail = (0..M)
        .map(|_| (0..=M).map(|_| amplitude * rng.range(-1.0, 1.0)).collect())
        .collect();
    let data = PolyharmonicData {
        kernel: Kernel::Cubic,
        centre,
        scale,
        axis_scale: Some(axis_scale),
        points,
        weights,
        tail,
        region: RegionData::Box {
            lower: bounds.iter().map(|b| b[0]).collect(),
            upper: bounds.iter().map(|b| b[1]).collect(),
        },
    };
    Field::Polyharmonic(Polyharmonic::new(data).expect("a valid field"))
}

/// A version-2 map file for `machine` (a `K` inside `any`) written by the core's writer:
/// [`random_field`] over the kind's pose bounds.
pub fn v2_map_of<K: Kind<N, M>, const N: usize, const M: usize>(
    machine: &K,
    any: &AnyMachine,
    rng: &mut Rng,
    amplitude: f64,
) -> Option<(String, Field<M>)> {
    let field = random_field::<M>(machine.pose_bounds(), rng, amplitude)?;
    let commands: Vec<&str> = K::INFO.command_names().collect();
    let poses: [&str; M] = core::array::from_fn(|i| K::INFO.pose_axes[i].name);
    let digest = pkcal_ffi::adapter::machine_sha256(any);
    let audit = serde_json::json!({ "note": "a test map: random coefficients" });
    let file = V2MapFile::new(K::INFO.name, &commands, &poses, &digest, &field, audit);
    Some((file.to_json(), field))
}

/// [`v2_map_of`] for a machine of any kind.
pub fn v2_map_json(any: &AnyMachine, rng: &mut Rng, amplitude: f64) -> Option<String> {
    with_machine!(any, m => v2_map_of(m, any, rng, amplitude).map(|(text, _)| text))
}

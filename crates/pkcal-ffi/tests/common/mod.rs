//! Shared by the tests and the bench: machines (the paper's and random ones), maps built
//! the way `pkcal calibrate` builds them, and safe wrappers that load through the C ABI.
#![allow(dead_code, unsafe_code)] // each test binary uses its own subset

use pkcal_calib::maps::{Method, Sample, Smoothing, fit_map};
use pkcal_core::kind::Kind;
use pkcal_core::{Geometry, Mechanism, Pose, Scissor};
use pkcal_ffi::{PkcalError, PkcalMachine, PkcalMap, PkcalStatus};
use pkcal_io::machine_to_toml;
use pkcal_io::map::MapFile;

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

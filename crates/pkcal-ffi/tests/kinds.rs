//! Every registered kind through the C ABI, written once over the registry: a kind added
//! to pkcal-core is tested here without a change. Its default machine with random errors
//! loads from its machine file; dims, names and the kinematics equal the Rust calls bit
//! for bit; wrong lengths are refused.
#![allow(unsafe_code)]

mod common;

use std::ffi::CStr;

use common::{Rng, load_machine};
use pkcal_core::kind::Kind;
use pkcal_core::nalgebra::SVector;
use pkcal_core::{AnyMachine, KINDS, with_machine};
use pkcal_ffi::*;
use pkcal_io::machine_file::any_machine_to_toml;

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

fn name(p: *const core::ffi::c_char) -> &'static str {
    assert!(!p.is_null());
    // SAFETY: the library returns static NUL-terminated strings.
    unsafe { CStr::from_ptr(p) }.to_str().expect("utf-8")
}

/// Admissible poses drawn in the kind's bounding box (at most `count`, from 200 × `count` draws).
fn poses<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    rng: &mut Rng,
    count: usize,
) -> Vec<SVector<f64, M>> {
    let bounds = m.pose_bounds();
    (0..200 * count)
        .map(|_| SVector::<f64, M>::from_fn(|i, _| rng.range(bounds[i][0], bounds[i][1])))
        .filter(|p| m.check_pose(p).is_ok())
        .take(count)
        .collect()
}

/// (status, output) of a single-row entry point.
type Call = unsafe extern "C" fn(*const PkcalMachine, *const f64, usize, *mut f64, usize) -> PkcalStatus;

fn call(f: Call, h: *const PkcalMachine, x: &[f64], out_len: usize) -> (PkcalStatus, Vec<f64>) {
    let mut y = vec![f64::NAN; out_len];
    // SAFETY: live handle; buffers valid for their lengths.
    let s = unsafe { f(h, x.as_ptr(), x.len(), y.as_mut_ptr(), y.len()) };
    (s, y)
}

fn same<const A: usize>(
    got: (PkcalStatus, Vec<f64>),
    want: Result<SVector<f64, A>, pkcal_core::KinematicsError>,
) {
    match want {
        Ok(v) => assert_eq!((got.0, bits(&got.1)), (PkcalStatus::Ok, bits(v.as_slice()))),
        Err(e) => assert_ne!(got.0, PkcalStatus::Ok, "Rust: {e}"),
    }
}

fn check_kind<K: Kind<N, M>, const N: usize, const M: usize>(m: &K, h: *const PkcalMachine, rng: &mut Rng) {
    let (mut n, mut dims_m) = (0, 0);
    // SAFETY: live handle; writable outputs.
    assert_eq!(
        unsafe { pkcal_machine_dims(h, &mut n, &mut dims_m) },
        PkcalStatus::Ok
    );
    assert_eq!((n, dims_m), (N, M));
    // SAFETY: live handle.
    unsafe {
        assert_eq!(name(pkcal_machine_kind(h)), K::INFO.name);
        for (i, axis) in K::INFO.command_axes.iter().enumerate() {
            assert_eq!(name(pkcal_machine_command_axis(h, i)), axis.name);
        }
        for (i, axis) in K::INFO.pose_axes.iter().enumerate() {
            assert_eq!(name(pkcal_machine_pose_axis(h, i)), axis.name);
        }
        assert!(pkcal_machine_command_axis(h, N).is_null() && pkcal_machine_pose_axis(h, M).is_null());
    }
    let poses = poses(m, rng, 40);
    assert!(!poses.is_empty(), "{}: no admissible pose drawn", K::INFO.name);
    for p in &poses {
        let ideal = call(pkcal_ideal_inverse, h, p.as_slice(), N);
        same(ideal.clone(), m.ideal_inverse(p));
        same(call(pkcal_inverse, h, p.as_slice(), N), m.inverse(p));
        if ideal.0 == PkcalStatus::Ok {
            let q = SVector::<f64, N>::from_column_slice(&ideal.1);
            same(call(pkcal_forward, h, &ideal.1, M), m.forward(&q));
        }
        assert_eq!(
            call(pkcal_ideal_inverse, h, &p.as_slice()[..M - 1], N).0,
            PkcalStatus::BadLength
        );
        assert_eq!(
            call(pkcal_ideal_inverse, h, p.as_slice(), N + 1).0,
            PkcalStatus::BadLength
        );
    }
}

#[test]
fn every_registered_kind_matches_its_rust_model() {
    let mut rng = Rng(41);
    for info in KINDS {
        let nominal = AnyMachine::default_of(info).expect("registered");
        let errors: Vec<f64> = info
            .params
            .iter()
            .map(|p| p.typical * rng.range(-1.0, 1.0))
            .collect();
        let machine = nominal.try_with_params(&errors).expect("valid errors");
        let h = load_machine(&any_machine_to_toml(&machine)).expect("its machine file loads");
        with_machine!(&machine, m => check_kind(m, h, &mut rng));
        // SAFETY: not used after.
        unsafe { pkcal_machine_free(h) };
    }
}

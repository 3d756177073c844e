//! Every registered kind through the C ABI, written once over the registry: a kind added
//! to pkcal-core is tested here without a change. Its default machine with random errors
//! loads from its machine file; dims, names and the kinematics equal the Rust calls bit
//! for bit; wrong lengths are refused; a version-2 map of the kind, written by the core,
//! compensates through the C ABI bit for bit as the Rust call.
#![allow(unsafe_code)]

mod common;

use std::ffi::CStr;

use common::{Rng, load_machine, load_map};
use pkcal_core::compensation::{Outside, compensate};
use pkcal_core::field::Field;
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
        with_machine!(&machine, m => check_v2_map(m, &machine, h, &mut rng));
        // SAFETY: not used after.
        unsafe { pkcal_machine_free(h) };
    }
}

/// `pkcal_compensate` of one target (status, command).
fn compensate_c(
    map: *const PkcalMap,
    h: *const PkcalMachine,
    p: &[f64],
    n: usize,
    policy: i32,
) -> (PkcalStatus, Vec<f64>) {
    let mut q = vec![f64::NAN; n];
    // SAFETY: live handles; buffers valid for their lengths.
    let s = unsafe { pkcal_compensate(map, h, p.as_ptr(), p.len(), q.as_mut_ptr(), q.len(), policy) };
    (s, q)
}

/// What `pkcal compensate` does for one target, in Rust.
fn compensate_rust<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    field: &Field<M>,
    p: &SVector<f64, M>,
    outside: Outside,
) -> Result<SVector<f64, N>, String> {
    m.check_pose(p).map_err(|e| e.to_string())?;
    let q = compensate(m, field, p, outside).map_err(|e| e.to_string())?;
    m.check_command(&q).map_err(|e| e.to_string())?;
    Ok(q)
}

/// A version-2 map of the kind, written by the core's writer, loads through the C ABI and
/// compensates bit for bit as the Rust call, single and batched (a tensor spline for kinds
/// of at most 3 pose coordinates, a 6-D polyharmonic field for the Stewart platform).
fn check_v2_map<K: Kind<N, M>, const N: usize, const M: usize>(
    m: &K,
    any: &AnyMachine,
    h: *const PkcalMachine,
    rng: &mut Rng,
) {
    let (text, field) = common::v2_map_of(m, any, rng, 0.05).expect("every kind has version-2 maps");
    let map = load_map(&text, h).expect("the version-2 map loads");
    let mut compensated = 0;
    let targets = poses(m, rng, 40);
    for (policy, outside) in [
        (0, Outside::Refuse),
        (1, Outside::Clamp),
        (2, Outside::Extrapolate),
    ] {
        for p in &targets {
            let got = compensate_c(map, h, p.as_slice(), N, policy);
            match compensate_rust(m, &field, p, outside) {
                Ok(q) => {
                    assert_eq!(
                        (got.0, bits(&got.1)),
                        (PkcalStatus::Ok, bits(q.as_slice())),
                        "{p}"
                    );
                    compensated += 1;
                }
                Err(e) => assert_ne!(got.0, PkcalStatus::Ok, "{p}: Rust says {e}"),
            }
        }
        // The batch equals the single calls, up to the first failure.
        let flat: Vec<f64> = targets.iter().flat_map(|p| p.iter().copied()).collect();
        let mut out = vec![f64::NAN; N * targets.len()];
        let mut done = usize::MAX;
        // SAFETY: live handles; buffers valid for their lengths.
        let s = unsafe {
            pkcal_compensate_batch(
                map,
                h,
                targets.len(),
                flat.as_ptr(),
                flat.len(),
                out.as_mut_ptr(),
                out.len(),
                policy,
                &mut done,
            )
        };
        for (k, p) in targets.iter().enumerate().take(done) {
            assert_eq!(
                bits(&out[N * k..N * (k + 1)]),
                bits(&compensate_c(map, h, p.as_slice(), N, policy).1)
            );
        }
        assert_eq!(s == PkcalStatus::Ok, done == targets.len());
    }
    eprintln!(
        "{}: {compensated} of {} compensated with its version-2 map",
        K::INFO.name,
        3 * targets.len()
    );
    assert!(compensated >= targets.len(), "{compensated}");
    // SAFETY: not used after.
    unsafe { pkcal_map_free(map) };
}

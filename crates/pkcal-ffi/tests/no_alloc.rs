//! After loading, the kinematics, batch and compensation entry points do not allocate: a
//! counting global allocator sees no allocation, reallocation or free while they run, on
//! success and on every failure path.
#![allow(unsafe_code)]

mod common;
#[path = "common/counting.rs"]
mod counting;

use common::{Rng, load_machine, load_map, machine_text, map_json, random_errors};
use counting::allocations;
use pkcal_calib::maps::Method;
use pkcal_core::kind::Kind;
use pkcal_core::{AnyMachine, KINDS, Mechanism, Scissor, with_machine};
use pkcal_ffi::*;
use pkcal_io::machine_file::any_machine_to_toml;

#[test]
fn the_counter_sees_an_allocation() {
    // The instrument works: a Vec is counted (alloc and free).
    assert_eq!(allocations(|| drop(std::hint::black_box(vec![1u8; 16]))), 2);
}

/// Every kinematics entry point, on success and on failure.
/// The statuses go into `s`, which has room for them (pushing does not allocate).
fn kinematics_calls(
    m: *const PkcalMachine,
    poses: &[f64],
    commands: &mut [f64],
    back: &mut [f64],
    s: &mut Vec<PkcalStatus>,
) {
    let n = poses.len() / 2;
    let mut done = 0;
    let mut q = [0.0; 2];
    // SAFETY: live handle; buffers valid for the lengths passed (or NULL, refused).
    unsafe {
        s.push(pkcal_ideal_inverse_batch(
            m,
            n,
            poses.as_ptr(),
            poses.len(),
            commands.as_mut_ptr(),
            commands.len(),
            &mut done,
        ));
        s.push(pkcal_forward_batch(
            m,
            n,
            commands.as_ptr(),
            commands.len(),
            back.as_mut_ptr(),
            back.len(),
            &mut done,
        ));
        s.push(pkcal_inverse_batch(
            m,
            n,
            poses.as_ptr(),
            poses.len(),
            back.as_mut_ptr(),
            back.len(),
            &mut done,
        ));
        s.push(pkcal_ideal_inverse(m, poses.as_ptr(), 2, q.as_mut_ptr(), 2));
        s.push(pkcal_forward(m, commands.as_ptr(), 2, q.as_mut_ptr(), 2));
        s.push(pkcal_inverse(m, poses.as_ptr(), 2, q.as_mut_ptr(), 2));
        s.push(pkcal_check_pose(m, poses.as_ptr(), 2));
        s.push(pkcal_check_command(m, commands.as_ptr(), 2));
        // Failures: NaN, outside, NULL, lengths, n too large.
        s.push(pkcal_ideal_inverse(
            m,
            [f64::NAN, 1.0].as_ptr(),
            2,
            q.as_mut_ptr(),
            2,
        ));
        s.push(pkcal_ideal_inverse(
            m,
            [700.0, 300.0].as_ptr(),
            2,
            q.as_mut_ptr(),
            2,
        ));
        s.push(pkcal_forward(m, [0.0, 600.0].as_ptr(), 2, q.as_mut_ptr(), 2));
        s.push(pkcal_inverse(m, [900.0, 300.0].as_ptr(), 2, q.as_mut_ptr(), 2));
        s.push(pkcal_check_pose(m, [700.0, 300.0].as_ptr(), 2));
        s.push(pkcal_forward(
            core::ptr::null(),
            commands.as_ptr(),
            2,
            q.as_mut_ptr(),
            2,
        ));
        s.push(pkcal_forward(m, commands.as_ptr(), 3, q.as_mut_ptr(), 2));
        s.push(pkcal_forward_batch(
            m,
            n + 1,
            commands.as_ptr(),
            commands.len(),
            back.as_mut_ptr(),
            back.len(),
            &mut done,
        ));
        let mut dims = (0, 0);
        s.push(pkcal_machine_dims(m, &mut dims.0, &mut dims.1));
        std::hint::black_box(pkcal_machine_kind(m));
        std::hint::black_box(pkcal_machine_pose_axis(m, 1));
        std::hint::black_box(pkcal_status_str(3));
    }
}

#[test]
fn kinematics_and_batches_do_not_allocate() {
    let mut rng = Rng(17);
    let machine = Scissor::paper_2015()
        .to_nominal()
        .with_params(&random_errors(&mut rng, 2.0));
    let m = load_machine(&machine_text(&machine)).expect("loads");
    let n = 1000;
    let poses: Vec<f64> = (0..n)
        .flat_map(|k| [160.0 + 0.38 * k as f64, 210.0 + 0.18 * k as f64])
        .collect();
    let (mut commands, mut back) = (vec![0.0; 2 * n], vec![0.0; 2 * n]);
    let mut statuses = Vec::with_capacity(32);
    let calls = allocations(|| kinematics_calls(m, &poses, &mut commands, &mut back, &mut statuses));
    assert_eq!(statuses.len(), 17);
    assert_eq!(
        calls, 0,
        "allocator calls during the kinematics: statuses {statuses:?}"
    );
    // The calls did run, and the failures failed.
    assert!(
        statuses[..8].iter().all(|s| *s == PkcalStatus::Ok),
        "{statuses:?}"
    );
    assert!(
        statuses[8..16].iter().all(|s| *s != PkcalStatus::Ok),
        "{statuses:?}"
    );
    assert_eq!(statuses[16], PkcalStatus::Ok);
    // SAFETY: not used after.
    unsafe { pkcal_machine_free(m) };
}

#[test]
fn compensation_does_not_allocate_with_either_map() {
    let mut rng = Rng(23);
    let nominal = Scissor::paper_2015().to_nominal();
    let real = nominal.with_params(&random_errors(&mut rng, 2.0));
    let hybrid = nominal.with_params(&random_errors(&mut rng, 1.0));
    for (model, method) in [
        (nominal, Method::Bicubic),
        (nominal, Method::Scattered),
        (hybrid, Method::Bicubic),
    ] {
        let m = load_machine(&machine_text(&model)).expect("loads");
        let other = load_machine(&machine_text(&real)).expect("loads");
        let map = load_map(&map_json(&model, &real, method, 9, 7), m).expect("loads");
        let n = 500;
        let targets: Vec<f64> = (0..n)
            .flat_map(|k| [170.0 + 0.7 * k as f64, 220.0 + 0.3 * k as f64])
            .collect();
        let mut out = vec![0.0; 2 * n];
        let mut q = [0.0; 2];
        let mut s = Vec::with_capacity(16);
        let mut done = 0;
        let calls = allocations(|| {
            // SAFETY: live handles; buffers valid for the lengths passed.
            unsafe {
                for policy in 0..3 {
                    s.push(pkcal_compensate_batch(
                        map,
                        m,
                        n,
                        targets.as_ptr(),
                        targets.len(),
                        out.as_mut_ptr(),
                        out.len(),
                        policy,
                        &mut done,
                    ));
                    s.push(pkcal_compensate(
                        map,
                        m,
                        targets.as_ptr(),
                        2,
                        q.as_mut_ptr(),
                        2,
                        policy,
                    ));
                }
                // Failures: outside the map, the workspace, another machine, NaN, NULL, policy.
                s.push(pkcal_compensate(
                    map,
                    m,
                    [120.0, 300.0].as_ptr(),
                    2,
                    q.as_mut_ptr(),
                    2,
                    0,
                ));
                s.push(pkcal_compensate(
                    map,
                    m,
                    [700.0, 300.0].as_ptr(),
                    2,
                    q.as_mut_ptr(),
                    2,
                    0,
                ));
                s.push(pkcal_compensate(
                    map,
                    other,
                    targets.as_ptr(),
                    2,
                    q.as_mut_ptr(),
                    2,
                    0,
                ));
                s.push(pkcal_compensate(
                    map,
                    m,
                    [f64::NAN, 300.0].as_ptr(),
                    2,
                    q.as_mut_ptr(),
                    2,
                    0,
                ));
                s.push(pkcal_compensate(
                    map,
                    m,
                    core::ptr::null(),
                    2,
                    q.as_mut_ptr(),
                    2,
                    0,
                ));
                s.push(pkcal_compensate(
                    map,
                    m,
                    targets.as_ptr(),
                    2,
                    q.as_mut_ptr(),
                    2,
                    9,
                ));
            }
        });
        assert_eq!(
            calls, 0,
            "{method:?}: allocator calls during the compensation: statuses {s:?}"
        );
        assert!(s[..6].iter().all(|x| *x == PkcalStatus::Ok), "{method:?}: {s:?}");
        assert!(s[6..].iter().all(|x| *x != PkcalStatus::Ok), "{method:?}: {s:?}");
        // SAFETY: not used after.
        unsafe {
            pkcal_map_free(map);
            pkcal_machine_free(other);
            pkcal_machine_free(m);
        }
    }
}

#[test]
fn compensation_with_a_version_2_map_does_not_allocate_for_any_kind() {
    let mut rng = Rng(29);
    for info in KINDS {
        let machine = AnyMachine::default_of(info).expect("registered");
        let Some(text) = common::v2_map_json(&machine, &mut rng, 0.05) else {
            continue; // no version-2 map for more than 3 pose coordinates
        };
        let m = load_machine(&any_machine_to_toml(&machine)).expect("loads");
        let map = load_map(&text, m).expect("loads");
        let (n_commands, n_pose) = with_machine!(&machine, k => dims(k));
        // The centre of the kind's pose bounds, repeated: admissible for every kind here.
        let centre: Vec<f64> =
            with_machine!(&machine, k => k.pose_bounds().iter().map(|[a, b]| 0.5 * (a + b)).collect());
        let rows = 200;
        let targets: Vec<f64> = (0..rows).flat_map(|_| centre.iter().copied()).collect();
        let mut out = vec![0.0; n_commands * rows];
        let mut q = vec![0.0; n_commands];
        let mut bad = centre.clone();
        bad[0] = f64::NAN;
        let mut s = Vec::with_capacity(16);
        let mut done = 0;
        let calls = allocations(|| {
            // SAFETY: live handles; buffers valid for the lengths passed.
            unsafe {
                for policy in 0..3 {
                    s.push(pkcal_compensate_batch(
                        map,
                        m,
                        rows,
                        targets.as_ptr(),
                        targets.len(),
                        out.as_mut_ptr(),
                        out.len(),
                        policy,
                        &mut done,
                    ));
                    s.push(pkcal_compensate(
                        map,
                        m,
                        centre.as_ptr(),
                        n_pose,
                        q.as_mut_ptr(),
                        n_commands,
                        policy,
                    ));
                }
                s.push(pkcal_compensate(
                    map,
                    m,
                    bad.as_ptr(),
                    n_pose,
                    q.as_mut_ptr(),
                    n_commands,
                    0,
                ));
                s.push(pkcal_compensate(
                    map,
                    m,
                    centre.as_ptr(),
                    n_pose - 1,
                    q.as_mut_ptr(),
                    n_commands,
                    0,
                ));
            }
        });
        assert_eq!(
            calls, 0,
            "{}: allocator calls during the compensation: {s:?}",
            info.name
        );
        assert!(
            s[..6].iter().all(|x| *x == PkcalStatus::Ok),
            "{}: {s:?}",
            info.name
        );
        assert_eq!(
            s[6..],
            [PkcalStatus::NotFinite, PkcalStatus::BadLength],
            "{}",
            info.name
        );
        // SAFETY: not used after.
        unsafe {
            pkcal_map_free(map);
            pkcal_machine_free(m);
        }
    }
}

fn dims<K: Kind<N, M>, const N: usize, const M: usize>(_: &K) -> (usize, usize) {
    (N, M)
}

//! Every per-move entry point allocates nothing, for a machine of every registered kind and
//! on every path: success; each argument check (NULL for each pointer, lengths 0, N-1,
//! N+1 and huge, a batch count whose `n * N` overflows, aliasing buffers, an unknown
//! policy, a map for another machine); NaN and infinite values at every coordinate; and the
//! kinematics failures that extreme values reach (outside the workspace, outside a
//! formula's domain, links that do not assemble, solvers that do not converge, singular
//! Jacobians), single and batch, with and without a version-2 map.
#![allow(unsafe_code)]

mod common;
#[path = "common/counting.rs"]
mod counting;

use common::{Rng, load_machine, load_map, v2_map_json};
use counting::allocations;
use pkcal_core::kind::Kind;
use pkcal_core::{AnyMachine, KINDS, with_machine};
use pkcal_ffi::*;
use pkcal_io::machine_file::any_machine_to_toml;

const MAX: usize = 6;

type Single = unsafe extern "C" fn(*const PkcalMachine, *const f64, usize, *mut f64, usize) -> PkcalStatus;
type Batch = unsafe extern "C" fn(
    *const PkcalMachine,
    usize,
    *const f64,
    usize,
    *mut f64,
    usize,
    *mut usize,
) -> PkcalStatus;

/// A kinematics direction: its single and batch calls, and whether its input is a pose.
const OPS: [(Single, Batch, bool); 3] = [
    (pkcal_ideal_inverse, pkcal_ideal_inverse_batch, true),
    (pkcal_forward, pkcal_forward_batch, false),
    (pkcal_inverse, pkcal_inverse_batch, true),
];

/// Values put at each coordinate in turn: non-finite, huge, far, tiny, signed zero.
const VALUES: [f64; 13] = [
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e308,
    -1e308,
    1e6,
    -1e6,
    1e3,
    -1e3,
    5e-324,
    -0.0,
    f64::MAX,
    f64::MIN_POSITIVE,
];

/// The statuses seen, counted by code (an array: recording does not allocate).
#[derive(Default)]
struct Seen([usize; 17]);

impl Seen {
    fn add(&mut self, s: PkcalStatus) {
        self.0[s as usize] += 1;
    }

    fn has(&self, s: PkcalStatus) -> bool {
        self.0[s as usize] > 0
    }
}

/// A loaded machine with its dimensions, a pose in its workspace and that pose's command.
struct Subject {
    m: *mut PkcalMachine,
    n: usize,
    dim: usize,
    pose: [f64; MAX],
    command: [f64; MAX],
}

impl Subject {
    fn input(&self, from_pose: bool) -> ([f64; MAX], usize, usize) {
        if from_pose {
            (self.pose, self.dim, self.n)
        } else {
            (self.command, self.n, self.dim)
        }
    }
}

fn dims<K: Kind<N, M>, const N: usize, const M: usize>(k: &K) -> (usize, usize, [f64; MAX]) {
    let mut centre = [0.0; MAX];
    for (c, [a, b]) in centre.iter_mut().zip(k.pose_bounds()) {
        *c = 0.5 * (a + b);
    }
    (N, M, centre)
}

fn subject(machine: &AnyMachine) -> Subject {
    let m = load_machine(&any_machine_to_toml(machine)).expect("loads");
    let (n, dim, pose) = with_machine!(machine, k => dims(k));
    let mut command = [0.0; MAX];
    // SAFETY: live handle, buffers of the lengths given.
    let s = unsafe { pkcal_inverse(m, pose.as_ptr(), dim, command.as_mut_ptr(), n) };
    assert_eq!(
        s,
        PkcalStatus::Ok,
        "{}: the centre of the pose bounds",
        machine.info().name
    );
    Subject {
        m,
        n,
        dim,
        pose,
        command,
    }
}

/// NULL pointers, wrong and huge lengths, overflowing counts and aliasing, every call.
fn argument_checks(s: &Subject, seen: &mut Seen) {
    let mut out = [0.0; MAX + 1];
    let mut done = 0;
    let o = out.as_mut_ptr();
    for (one, many, from_pose) in OPS {
        let (x, a, b) = s.input(from_pose);
        let x = x.as_ptr();
        let null = core::ptr::null_mut();
        // SAFETY: live handle (or NULL); buffers valid for the lengths that are read (the
        // huge ones are refused before anything is read).
        unsafe {
            seen.add(one(s.m, x, a, o, b));
            seen.add(one(core::ptr::null(), x, a, o, b));
            seen.add(one(s.m, core::ptr::null(), a, o, b));
            seen.add(one(s.m, x, a, null, b));
            for len in [0, 1, a - 1, a + 1, usize::MAX, usize::MAX / 16, 1 << 40] {
                if len != a {
                    seen.add(one(s.m, x, len, o, b));
                }
            }
            seen.add(one(s.m, x, a, o, b + 1));
            seen.add(one(s.m, x, a, x.cast_mut(), b));
            seen.add(many(s.m, 1, x, a, o, b, &mut done));
            seen.add(many(s.m, 1, x, a, o, b, null.cast()));
            seen.add(many(s.m, 0, x, 0, o, 0, &mut done));
            for n in [2, usize::MAX, usize::MAX / a + 1, usize::MAX / b + 1] {
                seen.add(many(s.m, n, x, a, o, b, &mut done));
            }
            seen.add(many(core::ptr::null(), 1, x, a, o, b, &mut done));
            seen.add(many(s.m, 1, x, a, x.cast_mut(), b, &mut done));
            seen.add(pkcal_check_pose(s.m, s.pose.as_ptr(), s.dim + 1));
            seen.add(pkcal_check_command(s.m, core::ptr::null(), s.n));
            let mut d = (0, 0);
            seen.add(pkcal_machine_dims(s.m, &mut d.0, &mut d.1));
            seen.add(pkcal_machine_dims(s.m, null.cast(), &mut d.1));
            std::hint::black_box(pkcal_machine_kind(s.m));
            std::hint::black_box(pkcal_machine_command_axis(s.m, usize::MAX));
            std::hint::black_box(pkcal_machine_pose_axis(s.m, 0));
            std::hint::black_box(pkcal_status_str(-1));
        }
    }
}

/// Every value of [`VALUES`] at every coordinate, single, in the middle row of a batch,
/// and in the checks.
fn value_sweep(s: &Subject, seen: &mut Seen) {
    let mut out = [0.0; 3 * MAX];
    let mut done = 0;
    for (one, many, from_pose) in OPS {
        let (valid, a, b) = s.input(from_pose);
        for i in 0..a {
            for v in VALUES {
                let mut rows = [0.0; 3 * MAX];
                for r in 0..3 {
                    rows[r * a..(r + 1) * a].copy_from_slice(&valid[..a]);
                }
                rows[a + i] = v;
                let x = rows[a..].as_ptr();
                // SAFETY: live handle, buffers valid for the lengths passed, not overlapping.
                unsafe {
                    seen.add(one(s.m, x, a, out.as_mut_ptr(), b));
                    seen.add(many(
                        s.m,
                        3,
                        rows.as_ptr(),
                        3 * a,
                        out.as_mut_ptr(),
                        3 * b,
                        &mut done,
                    ));
                    if from_pose {
                        seen.add(pkcal_check_pose(s.m, x, a));
                    } else {
                        seen.add(pkcal_check_command(s.m, x, a));
                    }
                }
            }
        }
    }
}

/// The compensation: each policy, each argument check, another machine and another
/// kind, and the value sweep on the targets.
fn compensation(s: &Subject, map: *const PkcalMap, others: [*const PkcalMachine; 2], seen: &mut Seen) {
    let mut out = [0.0; 3 * MAX];
    let mut done = 0;
    let (t, m, n) = (s.pose.as_ptr(), s.dim, s.n);
    let o = out.as_mut_ptr();
    // SAFETY: live handles (or NULL); buffers valid for the lengths that are read.
    unsafe {
        for policy in [0, 1, 2, 3, -1, i32::MAX] {
            seen.add(pkcal_compensate(map, s.m, t, m, o, n, policy));
            seen.add(pkcal_compensate_batch(map, s.m, 1, t, m, o, n, policy, &mut done));
        }
        for other in others {
            seen.add(pkcal_compensate(map, other, t, m, o, n, 0));
            seen.add(pkcal_compensate_batch(map, other, 1, t, m, o, n, 0, &mut done));
        }
        seen.add(pkcal_compensate(core::ptr::null(), s.m, t, m, o, n, 0));
        seen.add(pkcal_compensate(map, core::ptr::null(), t, m, o, n, 0));
        seen.add(pkcal_compensate(map, s.m, core::ptr::null(), m, o, n, 0));
        seen.add(pkcal_compensate(map, s.m, t, m, core::ptr::null_mut(), n, 0));
        seen.add(pkcal_compensate(map, s.m, t, m + 1, o, n, 0));
        seen.add(pkcal_compensate(map, s.m, t, usize::MAX, o, n, 0));
        seen.add(pkcal_compensate(map, s.m, t, m, t.cast_mut(), n, 0));
        seen.add(pkcal_compensate_batch(
            map,
            s.m,
            usize::MAX / m + 1,
            t,
            m,
            o,
            n,
            0,
            &mut done,
        ));
        for i in 0..m {
            for v in VALUES {
                let mut target = s.pose;
                target[i] = v;
                for policy in 0..3 {
                    seen.add(pkcal_compensate(map, s.m, target.as_ptr(), m, o, n, policy));
                }
            }
        }
    }
}

/// The statuses that must have been reached: OK, each argument check, NOT_FINITE and the
/// workspace.
const EXPECTED: [PkcalStatus; 6] = [
    PkcalStatus::Ok,
    PkcalStatus::NullPointer,
    PkcalStatus::BadLength,
    PkcalStatus::BadArgument,
    PkcalStatus::NotFinite,
    PkcalStatus::OutsideWorkspace,
];

#[test]
fn every_per_move_call_of_every_kind_allocates_nothing_on_any_path() {
    let mut rng = Rng(31);
    let mut union = Seen::default();
    let machines: Vec<AnyMachine> = KINDS
        .iter()
        .map(|info| AnyMachine::default_of(info).expect("registered"))
        .collect();
    for (k, machine) in machines.iter().enumerate() {
        let s = subject(machine);
        let mut params = machine.params();
        params[0] += 0.01;
        let twin = load_machine(&any_machine_to_toml(
            &machine.try_with_params(&params).expect("valid"),
        ))
        .expect("loads");
        let other_kind =
            load_machine(&any_machine_to_toml(&machines[(k + 1) % machines.len()])).expect("loads");
        let map = v2_map_json(machine, &mut rng, 0.05).map(|text| load_map(&text, s.m).expect("loads"));
        let mut seen = Seen::default();
        let calls = allocations(|| {
            argument_checks(&s, &mut seen);
            value_sweep(&s, &mut seen);
            if let Some(map) = map {
                compensation(&s, map, [twin.cast_const(), other_kind.cast_const()], &mut seen);
            }
        });
        let name = machine.info().name;
        assert_eq!(calls, 0, "{name}: allocator calls; statuses by code {:?}", seen.0);
        assert_eq!(seen.0[PkcalStatus::Panic as usize], 0, "{name}: {:?}", seen.0);
        for want in EXPECTED {
            assert!(seen.has(want), "{name}: {want:?} not reached: {:?}", seen.0);
        }
        if map.is_some() {
            assert!(seen.has(PkcalStatus::MapMismatch), "{name}: {:?}", seen.0);
        }
        for (u, c) in union.0.iter_mut().zip(seen.0) {
            *u += c;
        }
        // SAFETY: not used after.
        unsafe {
            if let Some(map) = map {
                pkcal_map_free(map);
            }
            pkcal_machine_free(other_kind);
            pkcal_machine_free(twin);
            pkcal_machine_free(s.m);
        }
    }
    // Across the kinds, the sweep reaches the kinematics failures too. SINGULAR is not
    // among them any more: the sweep reached it only through a delta told carriages 10³⁰⁸
    // mm apart, which the trilateration now reports as CANNOT_ASSEMBLE with the gap (the
    // delta's hostile pass); no other value of the sweep makes a singular configuration.
    let failures = [
        PkcalStatus::Domain,
        PkcalStatus::CannotAssemble,
        PkcalStatus::NoConvergence,
        PkcalStatus::OutsideMap,
    ];
    for want in failures {
        assert!(union.has(want), "{want:?} not reached: {:?}", union.0);
    }
    eprintln!("statuses reached, by code: {:?}", union.0);
}

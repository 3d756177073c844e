//! The scissor's batch forward kinematics, [`LANES`] poses at once.
//!
//! The real forward kinematics is two circle intersections in a row (two square roots and
//! two divisions each): a chain of long-latency operations that leaves most of the core
//! idle on one pose. Here each step runs on [`LANES`] independent poses at once, as plain
//! loops over arrays that the compiler turns into packed SSE2 instructions (`sqrtpd`,
//! `divpd`: two poses an instruction), with the same IEEE operations in the same order per
//! lane as [`Scissor::pivots`], so every pose is bit-identical to [`Scissor::forward`]
//! (`Mechanism::forward`). A group with a lane whose links cannot close goes to the scalar
//! call, lane by lane, which gives the error and its index exactly as the scalar loop does.
//! No `std::arch`, no `unsafe`: the workspace builds for baseline x86-64 and forbids unsafe
//! code, and the packed SSE2 form is what the baseline offers.

use crate::KinematicsError;
use crate::batch::{BatchError, check_rows, forward_each};
use crate::circle::intersect_lanes;

use super::Scissor;

/// Poses computed at once by the batch kernels: eight, four SSE2 registers of two, so that
/// four independent chains of packed square roots and divisions overlap. (In the
/// `batch4096` bench, alternated under load, 8 lanes took 47–67 µs per 4096 poses against
/// 81–85 µs for 4 and 131–186 µs for the scalar loop.)
pub const LANES: usize = 8;

impl Scissor {
    /// The real forward kinematics of `L` commands at once: `Some([x, y])` (mm), lane `i`
    /// bit-identical to `forward((d1[i], d2[i]))`, when every lane's links close; `None`
    /// when one lane's do not (then [`Scissor::forward`] gives that lane's error).
    #[inline(always)]
    #[must_use]
    pub fn forward_lanes<const L: usize>(&self, d1: &[f64; L], d2: &[f64; L]) -> Option<[[f64; L]; 2]> {
        let e = &self.errors;
        let [l_ac, _, l_bc, _, l_pe, l_qe] = self.links;
        let (sg, cg) = (self.sin_gamma, self.cos_gamma);
        let (mut pa, mut pb) = ([[0.0; L]; 2], [[0.0; L]; 2]);
        for i in 0..L {
            // As `pivots`: a_i = (1 + s_i) d_i + e_i, then A, B on the tilted rail.
            let a1 = (1.0 + e.s1) * d1[i] + e.e1;
            let a2 = (1.0 + e.s2) * d2[i] + e.e2;
            pa[0][i] = e.h1 + a1 * sg;
            pa[1][i] = a1 * cg;
            pb[0][i] = e.h2 + a2 * sg;
            pb[1][i] = a2 * cg;
        }
        let (pc, meet_c) = intersect_lanes(&pa, &pb, l_ac, l_bc);
        let (mut pp, mut pq) = ([[0.0; L]; 2], [[0.0; L]; 2]);
        for k in 0..2 {
            for i in 0..L {
                // As `pivots`: P = A + k1 (C − A), Q = B + k2 (C − B), per coordinate.
                pp[k][i] = pa[k][i] + self.k1 * (pc[k][i] - pa[k][i]);
                pq[k][i] = pb[k][i] + self.k2 * (pc[k][i] - pb[k][i]);
            }
        }
        let (pe, meet_e) = intersect_lanes(&pq, &pp, l_qe, l_pe);
        (meet_c & meet_e).then_some(pe)
    }

    /// [`Scissor::forward_lanes`] on one group of [`LANES`], as a function of its own: where
    /// it is inlined into a loop, the compiler may vectorise only part of it (the loads
    /// around it change its choices), so both layouts call this one body.
    #[inline(never)]
    fn group(&self, d1: &[f64; LANES], d2: &[f64; LANES]) -> Option<[[f64; LANES]; 2]> {
        self.forward_lanes(d1, d2)
    }

    /// [`crate::Mechanism::forward_batch`] of the scissor: [`LANES`] poses at a time.
    pub(super) fn forward_batch_lanes(
        &self,
        commands: [&[f64]; 2],
        poses: [&mut [f64]; 2],
    ) -> Result<(), BatchError<KinematicsError>> {
        let [d1, d2] = commands;
        let [x, y] = poses;
        let n = d1.len();
        assert!(
            d2.len() == n && x.len() == n && y.len() == n,
            "batch slices must have one length, got {:?}",
            [d1.len(), d2.len(), x.len(), y.len()]
        );
        let groups = d1
            .chunks_exact(LANES)
            .zip(d2.chunks_exact(LANES))
            .zip(x.chunks_exact_mut(LANES).zip(y.chunks_exact_mut(LANES)));
        for (g, ((q1, q2), (p1, p2))) in groups.enumerate() {
            // `chunks_exact` gives LANES values, so the conversions succeed; were they to
            // fail, the scalar loop would still give the right poses.
            let arrays = <&[f64; LANES]>::try_from(q1)
                .ok()
                .zip(<&[f64; LANES]>::try_from(q2).ok());
            if let Some([px, py]) = arrays.and_then(|(l1, l2)| self.group(l1, l2)) {
                p1.copy_from_slice(&px);
                p2.copy_from_slice(&py);
            } else {
                forward_each(self, [q1, q2], [p1, p2]).map_err(|e| offset(e, g * LANES))?;
            }
        }
        let done = n - n % LANES;
        forward_each(self, [&d1[done..], &d2[done..]], [&mut x[done..], &mut y[done..]])
            .map_err(|e| offset(e, done))
    }

    /// [`crate::Mechanism::forward_rows`] of the scissor: blocks of [`BLOCK`] rows split into
    /// columns, [`Scissor::forward_batch_lanes`] on them, and the poses joined into rows.
    /// (Gathering each group's [`LANES`] commands from the rows straight into the kernel's
    /// registers would load what was just stored in halves, which stalls the load.)
    pub(super) fn forward_rows_lanes(
        &self,
        commands: &[f64],
        poses: &mut [f64],
    ) -> Result<(), BatchError<KinematicsError>> {
        check_rows::<2, 2>(commands.len(), poses.len());
        let blocks = commands.chunks(2 * BLOCK).zip(poses.chunks_mut(2 * BLOCK));
        for (b, (q, p)) in blocks.enumerate() {
            let rows = q.len() / 2;
            let (mut d1, mut d2) = ([0.0; BLOCK], [0.0; BLOCK]);
            for ((row, c1), c2) in q.chunks_exact(2).zip(d1.iter_mut()).zip(d2.iter_mut()) {
                (*c1, *c2) = (row[0], row[1]);
            }
            let (mut x, mut y) = ([0.0; BLOCK], [0.0; BLOCK]);
            let done = self.forward_batch_lanes([&d1[..rows], &d2[..rows]], [&mut x[..rows], &mut y[..rows]]);
            let written = done.as_ref().map_or_else(|e| e.index, |()| rows);
            for ((row, px), py) in p.chunks_exact_mut(2).zip(x).zip(y).take(written) {
                row.copy_from_slice(&[px, py]);
            }
            done.map_err(|e| offset(e, b * BLOCK))?;
        }
        Ok(())
    }
}

/// Rows split into columns at a time by [`Scissor::forward_rows_lanes`]: 2 KiB of columns
/// on the stack.
const BLOCK: usize = 64;

/// The error of a sub-batch that starts at `start`, with its index in the whole batch.
fn offset(e: BatchError<KinematicsError>, start: usize) -> BatchError<KinematicsError> {
    BatchError {
        index: start + e.index,
        source: e.source,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::{SplitMix, random_machine};
    use crate::{Command, Mechanism};
    use alloc::string::String;
    use alloc::vec::Vec;

    /// The bits and first failure of the scalar loop, written out here.
    fn scalar(m: &Scissor, d1: &[f64], d2: &[f64]) -> (Vec<u64>, Option<(usize, String)>) {
        let mut bits = Vec::new();
        for (k, (a, b)) in d1.iter().zip(d2).enumerate() {
            match m.forward(&Command::<2>::new(*a, *b)) {
                Ok(p) => bits.extend([p.x.to_bits(), p.y.to_bits()]),
                Err(e) => return (bits, Some((k, alloc::format!("{e:?}")))),
            }
        }
        (bits, None)
    }

    /// Every batch entry point against the scalar loop (`batch`'s check, which every kind
    /// can run).
    fn assert_batches_equal_scalar(m: &Scissor, d1: &[f64], d2: &[f64], what: &str) {
        let commands: Vec<Command<2>> = d1
            .iter()
            .zip(d2)
            .map(|(a, b)| Command::<2>::new(*a, *b))
            .collect();
        crate::batch::assert_forward_batches_equal_scalar(m, &commands, what);
    }

    /// Commands across the workspace and beyond: strokes overshot by half their width, gaps
    /// from −0.3 l to 2.3 l (links that cannot close beyond about 2 l).
    fn commands(m: &Scissor, rng: &mut SplitMix, n: usize) -> (Vec<f64>, Vec<f64>) {
        let [s0, s1] = m.geometry().stroke();
        let l = m.geometry().link_length();
        let d1: Vec<f64> = (0..n)
            .map(|_| rng.range(s0 - 0.5 * (s1 - s0), s1 + 0.5 * (s1 - s0)))
            .collect();
        let d2 = d1.iter().map(|d| d + rng.range(-0.3 * l, 2.3 * l)).collect();
        (d1, d2)
    }

    /// Commands whose links all close: gaps from 0.3 l to 1.5 l.
    fn closing(m: &Scissor, rng: &mut SplitMix, n: usize) -> (Vec<f64>, Vec<f64>) {
        let [s0, s1] = m.geometry().stroke();
        let l = m.geometry().link_length();
        let d1: Vec<f64> = (0..n).map(|_| rng.range(s0, s1)).collect();
        let d2 = d1.iter().map(|d| d + rng.range(0.3 * l, 1.5 * l)).collect();
        (d1, d2)
    }

    const SIZES: [usize; 14] = [0, 1, 2, 3, 4, 5, 7, 8, 9, 63, 64, 65, 130, 1001];

    #[test]
    fn batches_equal_the_scalar_calls_on_random_machines_and_commands() {
        let mut rng = SplitMix::new(15);
        for trial in 0..12 {
            // Within the tolerances, then three times beyond them.
            let scale = if trial < 6 { 1.0 } else { 3.0 };
            let m: Scissor = random_machine(&mut rng, scale);
            for n in SIZES {
                let (d1, d2) = commands(&m, &mut rng, n);
                assert_batches_equal_scalar(&m, &d1, &d2, "across and beyond");
                let (d1, d2) = closing(&m, &mut rng, n);
                assert_eq!(scalar(&m, &d1, &d2).1, None, "these links close");
                assert_batches_equal_scalar(&m, &d1, &d2, "closing");
            }
        }
    }

    #[test]
    fn one_failing_lane_gives_the_scalar_error_at_its_index() {
        let mut rng = SplitMix::new(12);
        let m: Scissor = random_machine(&mut rng, 1.0);
        let l = m.geometry().link_length();
        let n = 2 * crate::batch::CHUNK + 7;
        let (d1, d2) = closing(&m, &mut rng, n);
        let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e300];
        let at = [
            0,
            1,
            2,
            3,
            5,
            62,
            63,
            64,
            66,
            129,
            crate::batch::CHUNK + 2,
            n - 3,
            n - 1,
        ];
        for (j, k) in at.into_iter().enumerate() {
            for len in [k + 1, (k + 6).min(n), n] {
                let (mut a, mut b) = (d1[..len].to_vec(), d2[..len].to_vec());
                // The arms cannot reach: the gap is 3 l; or a non-finite or huge command.
                if j % 2 == 0 {
                    b[k] = a[k] + 3.0 * l;
                } else {
                    a[k] = bad[j / 2 % bad.len()];
                }
                let expected = scalar(&m, &a, &b).1.map(|f| f.0);
                assert_eq!(expected, Some(k), "the command at {k} fails");
                assert_batches_equal_scalar(&m, &a, &b, "one failing lane");
            }
        }
    }

    #[test]
    fn coincident_sliders_fail_as_the_scalar_call() {
        // On the nominal machine d1 = d2 puts A on B: the first circle test (L > 0) fails.
        let m = Scissor::nominal(m_geometry());
        let d1 = [300.0, 310.0, 320.0, 330.0, 340.0];
        let mut d2 = [400.0, 410.0, 420.0, 430.0, 440.0];
        d2[2] = d1[2];
        assert!(m.forward(&Command::<2>::new(d1[2], d2[2])).is_err());
        assert_batches_equal_scalar(&m, &d1, &d2, "coincident sliders");
    }

    #[test]
    fn a_lane_where_only_the_second_circle_fails_gives_its_error() {
        // Outer links 1 mm short: with |AB| = 2l − 1 the arms meet at C (2l long) but not
        // at E (P and Q are 2l − 1 apart, the outer links reach 2l − 2).
        let errors = super::super::ErrorParams {
            dl_pe: -1.0,
            dl_qe: -1.0,
            ..Default::default()
        };
        let m = Scissor::new(m_geometry(), errors).expect("valid");
        let l = m.geometry().link_length();
        let bad = Command::<2>::new(300.0, 300.0 + 2.0 * l - 1.0);
        match m.forward(&bad) {
            Err(KinematicsError::CannotAssemble { joint, .. }) => assert_eq!(joint, "E"),
            other => panic!("E should not assemble: {other:?}"),
        }
        let mut rng = SplitMix::new(3);
        let (d1, d2) = closing(&m, &mut rng, 70);
        for k in [0, 1, 2, 3, 4, 65, 69] {
            let (mut a, mut b) = (d1.clone(), d2.clone());
            (a[k], b[k]) = (bad.x, bad.y);
            assert_batches_equal_scalar(&m, &a, &b, "E fails");
        }
    }

    #[test]
    fn the_branch_free_row_check_agrees_with_check_command() {
        let m = Scissor::paper_2015();
        let g = m.geometry();
        let tol = super::super::COMMAND_TOLERANCE;
        let [s0, s1] = g.stroke();
        // Every limit, exactly, and one ulp either side, paired with a value well inside.
        let ulps = |v: f64| {
            [
                f64::from_bits(v.to_bits() - 1),
                v,
                f64::from_bits(v.to_bits() + 1),
            ]
        };
        let mut rows: Vec<[f64; 2]> = Vec::new();
        let mid = 0.5 * (s0 + s1);
        for v in [s0 - tol, s1 + tol].into_iter().flat_map(ulps) {
            rows.extend([[v, mid + 0.5 * g.min_gap()], [mid - 0.5 * g.min_gap(), v], [v, v]]);
        }
        for gap in [g.min_gap() - tol, g.max_gap() + tol].into_iter().flat_map(ulps) {
            rows.extend([[mid - 0.5 * gap, mid - 0.5 * gap + gap], [s0, s0 + gap]]);
        }
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, f64::MAX, -f64::MAX] {
            rows.extend([[bad, mid], [mid, bad], [bad, bad]]);
        }
        let mut rng = SplitMix::new(7);
        let (d1, d2) = commands(&m, &mut rng, 2000);
        rows.extend(d1.iter().zip(&d2).map(|(a, b)| [*a, *b]));
        let admitted = |q: &[f64; 2]| m.check_command(&Command::<2>::new(q[0], q[1])).is_ok();
        let (mut yes, mut no) = (0, 0);
        for q in &rows {
            assert_eq!(m.admits_command_rows(q), admitted(q), "{q:?}");
            if admitted(q) { yes += 1 } else { no += 1 }
        }
        assert!(yes > 20 && no > 20, "both verdicts drawn ({yes}, {no})");
        // Batches: admitted as a whole exactly when every row is.
        for batch in rows.chunks(7) {
            let flat: Vec<f64> = batch.iter().flatten().copied().collect();
            assert_eq!(m.admits_command_rows(&flat), batch.iter().all(admitted));
        }
        assert!(
            !m.admits_command_rows(&[mid]),
            "an odd number of values is no batch of rows"
        );
        assert!(m.admits_command_rows(&[]));
    }

    fn m_geometry() -> crate::Geometry {
        crate::Geometry::paper_2015()
    }

    #[test]
    fn lanes_of_every_width_agree_with_the_scalar_call() {
        let mut rng = SplitMix::new(2015);
        let m: Scissor = random_machine(&mut rng, 2.0);
        let (d1, d2) = commands(&m, &mut rng, 8 * 200);
        check_width::<1>(&m, &d1, &d2);
        check_width::<2>(&m, &d1, &d2);
        check_width::<3>(&m, &d1, &d2);
        check_width::<4>(&m, &d1, &d2);
        check_width::<8>(&m, &d1, &d2);
    }

    /// `forward_lanes::<L>` is `Some` exactly when every lane's scalar call succeeds, with
    /// the same bits.
    fn check_width<const L: usize>(m: &Scissor, d1: &[f64], d2: &[f64]) {
        let (mut some, mut none) = (0, 0);
        for (q1, q2) in d1.chunks_exact(L).zip(d2.chunks_exact(L)) {
            let l1: [f64; L] = core::array::from_fn(|i| q1[i]);
            let l2: [f64; L] = core::array::from_fn(|i| q2[i]);
            let scalar: Vec<_> = (0..L)
                .map(|i| m.forward(&Command::<2>::new(l1[i], l2[i])))
                .collect();
            match m.forward_lanes(&l1, &l2) {
                Some([x, y]) => {
                    some += 1;
                    for (i, s) in scalar.iter().enumerate() {
                        let p = s.as_ref().expect("Some only where every lane succeeds");
                        assert_eq!((x[i].to_bits(), y[i].to_bits()), (p.x.to_bits(), p.y.to_bits()));
                    }
                }
                None => {
                    none += 1;
                    assert!(scalar.iter().any(Result::is_err), "None only where a lane fails");
                }
            }
        }
        assert!(
            some > 0 && none > 0,
            "L = {L}: both outcomes drawn ({some}, {none})"
        );
    }
}

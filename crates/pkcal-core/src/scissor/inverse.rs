//! Every admissible command that puts the real machine on a target.
//!
//! With errors the forward map of the real machine can fold inside the command limits, so
//! that two commands (two assembly branches of the inverse) reach one target, and the
//! ideal command can be a poor start near the fold. The search starts damped Newton from
//! the ideal command and from the nearest points of a grid over the admissible commands,
//! and keeps every distinct solution within the command limits.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::Matrix2;

use super::Scissor;
use crate::mechanism::{Command, Mechanism, Pose};

/// Points per side of the grid of starting commands.
const GRID: usize = 64;
/// Grid points (nearest the target first) from which Newton starts.
const STARTS: usize = 16;
/// Residual at which a command solves the target, mm.
const TOLERANCE_MM: f64 = 1e-9;
/// Two solutions closer than this are one, mm.
const SAME_MM: f64 = 1e-6;
/// Newton steps from one start.
const MAX_STEPS: usize = 100;

/// The solutions of the real inverse kinematics for one target.
#[derive(Debug, Clone, PartialEq)]
pub struct InverseSolutions {
    /// Every distinct admissible command reaching the target (within 1e-9 mm), nearest
    /// the ideal command first (best-conditioned first when the target has no ideal
    /// command).
    pub commands: Vec<Command<2>>,
    /// The ideal model's command for the target, when it has one.
    pub ideal: Option<Command<2>>,
}

impl Scissor {
    /// Every admissible command (within the command limits of [`Mechanism::check_command`])
    /// that puts the real machine's end effector on `pose` (mm), nearest the ideal command
    /// first; empty when no admissible command reaches it.
    #[must_use]
    pub fn real_inverse_solutions(&self, pose: &Pose<2>) -> InverseSolutions {
        let ideal = self.ideal_inverse(pose).ok();
        let mut commands: Vec<Command<2>> = Vec::new();
        for start in ideal.into_iter().chain(self.grid_starts(pose)) {
            let Some(q) = self.damped_newton(pose, start) else {
                continue;
            };
            if self.check_command(&q).is_ok() && commands.iter().all(|c| (c - q).norm() > SAME_MM) {
                commands.push(q);
            }
        }
        let key = |q: &Command<2>| match ideal {
            Some(i) => (q - i).norm(),
            None => -self.jacobian(q).map_or(0.0, |j| j.determinant().abs()),
        };
        commands.sort_by(|a, b| key(a).total_cmp(&key(b)));
        InverseSolutions { commands, ideal }
    }

    /// The admissible grid commands whose end effector is nearest `pose`.
    fn grid_starts(&self, pose: &Pose<2>) -> Vec<Command<2>> {
        let [s0, s1] = self.geometry().stroke();
        let (g0, g1) = (self.geometry().min_gap(), self.geometry().max_gap());
        let at = |k: usize, lo: f64, hi: f64| lo + (hi - lo) * (k as f64 + 0.5) / GRID as f64;
        let mut near: Vec<(f64, Command<2>)> = (0..GRID * GRID)
            .filter_map(|k| {
                let (d1, gap) = (at(k % GRID, s0, s1), at(k / GRID, g0, g1));
                let q = Command::<2>::new(d1, d1 + gap);
                self.check_command(&q).ok()?;
                Some(((self.forward(&q).ok()? - pose).norm(), q))
            })
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0));
        near.into_iter().take(STARTS).map(|(_, q)| q).collect()
    }

    /// Newton's method with a backtracking line search on the residual, from `start`: the
    /// command solving `pose` within [`TOLERANCE_MM`], or `None`.
    fn damped_newton(&self, pose: &Pose<2>, start: Command<2>) -> Option<Command<2>> {
        let mut q = start;
        let mut r = self.forward(&q).ok()? - pose;
        for _ in 0..MAX_STEPS {
            if r.norm() <= TOLERANCE_MM {
                return Some(q);
            }
            let step = newton_step(&self.jacobian(&q).ok()?, &r)?;
            (q, r) = self.backtrack(pose, q, r.norm(), step)?;
        }
        None
    }

    /// The longest of the steps `step`, `step / 2`, ... that lowers the residual.
    fn backtrack(
        &self,
        pose: &Pose<2>,
        q: Command<2>,
        norm: f64,
        step: Command<2>,
    ) -> Option<(Command<2>, Pose<2>)> {
        let mut t = 1.0;
        while t > 1e-12 {
            let trial = q - step * t;
            if let Ok(p) = self.forward(&trial) {
                let r = p - pose;
                if r.norm() < norm {
                    return Some((trial, r));
                }
            }
            t *= 0.5;
        }
        None
    }
}

/// J⁻¹ r in closed form, or `None` where J is singular.
fn newton_step(j: &Matrix2<f64>, r: &Pose<2>) -> Option<Command<2>> {
    let det = j.determinant();
    if !(det.abs() > 1e-14 * j.norm_squared()) {
        return None;
    }
    Some(Matrix2::new(j.m22, -j.m12, -j.m21, j.m11) * r / det)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scissor::{ErrorParams, Geometry};

    /// A seeded uniform draw in [-1, 1) (xorshift; the test needs no RNG crate).
    fn draw(state: &mut u64) -> f64 {
        *state ^= *state << 13;
        *state ^= *state >> 7;
        *state ^= *state << 17;
        (*state >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }

    /// A machine with errors of the README's tolerances and more (e ±2 mm, h and dl
    /// ±0.5 mm, s ±1e-3, gamma ±1e-3 rad).
    fn random_machine(state: &mut u64, scale: f64) -> Scissor {
        let mut v = [0.0; 13];
        for (k, x) in v.iter_mut().enumerate() {
            let spread = match k {
                2 | 3 => 2.0,
                4..=6 => 1e-3,
                _ => 0.5,
            };
            *x = scale * spread * draw(state);
        }
        Scissor::new(Geometry::paper_2015(), ErrorParams::from_array(v)).expect("valid")
    }

    #[test]
    fn every_reachable_target_is_solved_and_every_solution_checks() {
        for scale in [1.0, 8.0] {
            solves_reachable_targets(scale);
        }
    }

    /// 20 random machines of errors `scale` × the tolerances above, 60 targets each.
    fn solves_reachable_targets(scale: f64) {
        let mut state = 0x9E37_79B9_7F4A_7C15;
        let (mut targets, mut several, mut old_refused) = (0, 0, 0);
        for _ in 0..20 {
            let m = random_machine(&mut state, scale);
            let [s0, s1] = m.geometry().stroke();
            while targets % 60 != 59 {
                let d1 = s0 + (s1 - s0) * (draw(&mut state) + 1.0) / 2.0;
                let gap = m.geometry().min_gap()
                    + (m.geometry().max_gap() - m.geometry().min_gap()) * (draw(&mut state) + 1.0) / 2.0;
                let q = Command::<2>::new(d1, d1 + gap);
                let (Ok(()), Ok(p)) = (m.check_command(&q), m.forward(&q)) else {
                    continue;
                };
                targets += 1;
                let old = m.check_pose(&p).and_then(|()| m.inverse(&p));
                old_refused += usize::from(old.is_err());
                let found = m.real_inverse_solutions(&p);
                assert!(
                    found.commands.iter().any(|c| (c - q).norm() < 1e-6),
                    "{q:?} reaches {p:?} but was not found: {found:?}"
                );
                for c in &found.commands {
                    assert!((m.forward(c).expect("assembles") - p).norm() <= TOLERANCE_MM);
                    assert!(m.check_command(c).is_ok());
                }
                if let (Some(i), [first, rest @ ..]) = (found.ideal, found.commands.as_slice()) {
                    assert!(rest.iter().all(|c| (c - i).norm() >= (first - i).norm()));
                }
                several += usize::from(found.commands.len() > 1);
            }
            targets += 1;
        }
        // The large errors exercise what the ideal start misses and the second branch.
        assert!(
            scale < 2.0 || (old_refused > 0 && several > 0),
            "{old_refused} {several}"
        );
        eprintln!(
            "errors ×{scale}: {targets} targets: {old_refused} refused by the nominal check and Newton from the ideal command; {several} with several commands"
        );
    }
}

//! The non-parametric calibration of Li et al. (2015), section 3 (spec section 4): measure
//! the pose that a command really reaches, map the measured pose back to actuator space
//! with the ideal inverse kinematics, and subtract the difference from the command.
//! No parameter is identified.

use pkcal_core::{Command, KinematicsError, Mechanism, Pose};

/// One correction step (paper eqs. 18–22, generalised to any step of the iteration):
/// with q_t = IK(target) the ideal command of the target, `command` the command that was
/// run and `measured` the pose it reached, the next command is
/// q − (IK(measured) − q_t). For the first step (q = q_t) this is eq. 21–22:
/// q'' = q − Δq with Δq = q' − q.
///
/// # Errors
/// When the measured pose is beyond the domain of the ideal inverse kinematics.
pub fn correct<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    nominal: &Mech,
    target_command: &Command<N>,
    command: &Command<N>,
    measured: &Pose<M>,
) -> Result<Command<N>, KinematicsError> {
    let reached = nominal.ideal_inverse(measured)?;
    Ok(command - (reached - target_command))
}

/// When to stop the iteration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IterationOptions {
    /// Correction steps to make at most (1: the paper's method).
    pub steps: usize,
    /// Stop early once a measured pose is within this distance of the target, mm. With a
    /// tolerance, the command after each step is measured to check it.
    pub tolerance: Option<f64>,
}

impl Default for IterationOptions {
    fn default() -> Self {
        Self {
            steps: 1,
            tolerance: None,
        }
    }
}

/// Why an iteration stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// All the steps asked for were made.
    Steps,
    /// A measured pose was within the tolerance.
    Tolerance,
}

/// The history of an iterated compensation of one target.
#[derive(Debug, Clone, PartialEq)]
pub struct Iteration<const N: usize, const M: usize> {
    /// The target pose, mm.
    pub target: Pose<M>,
    /// The commands run: `commands[0]` is the ideal command IK(target), `commands[k]` the
    /// command after k corrections; the last one is the result.
    pub commands: Vec<Command<N>>,
    /// `measured[k]` is the pose measured at `commands[k]`. Without a tolerance the last
    /// command is not measured (the paper's procedure).
    pub measured: Vec<Pose<M>>,
    /// Why the iteration stopped.
    pub stop: Stop,
}

impl<const N: usize, const M: usize> Iteration<N, M> {
    /// The compensated command: the last of [`Iteration::commands`].
    #[must_use]
    pub fn command(&self) -> Command<N> {
        // Never empty: it starts with the ideal command.
        self.commands[self.commands.len() - 1]
    }

    /// Distance of each measured pose from the target, mm.
    #[must_use]
    pub fn measured_errors(&self) -> Vec<f64> {
        self.measured.iter().map(|p| (p - self.target).norm()).collect()
    }
}

/// Iterated non-parametric compensation of one target (spec section 4): run the ideal
/// command, measure, correct; re-measure at the corrected command and correct again, for
/// `options.steps` steps or until a measured pose is within `options.tolerance`.
///
/// `measure` runs a command on the machine and returns the measured pose (a real
/// instrument, or a simulated one). Each target is independent of the others.
///
/// # Errors
/// The first error of `measure` or of the ideal kinematics.
pub fn iterate<Mech, F, E, const N: usize, const M: usize>(
    nominal: &Mech,
    target: &Pose<M>,
    mut measure: F,
    options: IterationOptions,
) -> Result<Iteration<N, M>, E>
where
    Mech: Mechanism<N, M>,
    F: FnMut(&Command<N>) -> Result<Pose<M>, E>,
    E: From<KinematicsError>,
{
    let target_command = nominal.ideal_inverse(target)?;
    let mut history = Iteration {
        target: *target,
        commands: vec![target_command],
        measured: Vec::with_capacity(options.steps + 1),
        stop: Stop::Steps,
    };
    let within = |p: &Pose<M>| options.tolerance.is_some_and(|tol| (p - target).norm() <= tol);
    let mut command = target_command;
    for _ in 0..options.steps {
        let measured = measure(&command)?;
        history.measured.push(measured);
        if within(&measured) {
            history.stop = Stop::Tolerance;
            return Ok(history);
        }
        command = correct(nominal, &target_command, &command, &measured)?;
        history.commands.push(command);
    }
    if options.tolerance.is_some() {
        let measured = measure(&command)?;
        history.measured.push(measured);
        if within(&measured) {
            history.stop = Stop::Tolerance;
        }
    }
    Ok(history)
}

#[cfg(test)]
mod tests {
    use super::*;
    use pkcal_core::Scissor;
    use pkcal_core::nalgebra::Matrix2;

    fn truth(real: &Scissor) -> impl FnMut(&Command<2>) -> Result<Pose<2>, KinematicsError> + '_ {
        move |q| real.forward(q)
    }

    #[test]
    fn one_step_leaves_the_second_order_residual() {
        // Independent prediction of the residual: with g(q) = IK(FK_real(q)) − q the
        // actuator-space error, one step leaves IK(FK_real(q1)) − q_t = g(q1) − g(q_t)
        // ≈ −G·g(q_t), G = ∂g/∂q, so the pose error is ≈ −J_ideal·G·g(q_t).
        let real = Scissor::paper_2015();
        let nominal = real.to_nominal();
        let g = |q: &Command<2>| nominal.ideal_inverse(&real.forward(q).expect("fk")).expect("ik") - q;
        for target in [
            Pose::<2>::new(150.0, 300.0),
            Pose::<2>::new(350.0, 300.0),
            Pose::<2>::new(550.0, 300.0),
            Pose::<2>::new(350.0, 200.0),
        ] {
            let it = iterate(&nominal, &target, truth(&real), IterationOptions::default()).expect("runs");
            assert_eq!(it.commands.len(), 2);
            assert_eq!(it.measured.len(), 1);
            let after = real.forward(&it.command()).expect("fk") - target;
            let qt = it.commands[0];
            let h = 1e-4;
            let mut big_g = Matrix2::zeros();
            for k in 0..2 {
                let mut dq = Command::<2>::zeros();
                dq[k] = h;
                big_g.set_column(k, &((g(&(qt + dq)) - g(&(qt - dq))) / (2.0 * h)));
            }
            let predicted = -nominal.ideal_jacobian(&qt).expect("regular") * big_g * g(&qt);
            let before = (real.forward(&qt).expect("fk") - target).norm();
            assert!(after.norm() < 1e-3 * before, "after {after} before {before}");
            // Agreement to third order: the relative mismatch is of the size of G.
            assert!(
                (after - predicted).norm() <= 0.05 * predicted.norm() + 1e-9,
                "{after} vs {predicted}"
            );
        }
    }

    #[test]
    fn iteration_converges_to_the_real_inverse() {
        let real = Scissor::paper_2015();
        let nominal = real.to_nominal();
        let target = Pose::<2>::new(420.0, 260.0);
        let it = iterate(
            &nominal,
            &target,
            truth(&real),
            IterationOptions {
                steps: 4,
                tolerance: None,
            },
        )
        .expect("runs");
        let exact = real.inverse(&target).expect("converges");
        assert!(
            (it.command() - exact).norm() < 1e-9,
            "{} vs {exact}",
            it.command()
        );
        // Each step shrinks the error: a contraction.
        let errors: Vec<f64> = it
            .commands
            .iter()
            .map(|q| (real.forward(q).expect("fk") - target).norm())
            .collect();
        for w in errors.windows(2).take(3) {
            assert!(w[1] < 0.01 * w[0], "{errors:?}");
        }
    }

    #[test]
    fn tolerance_stops_early_and_measures_the_result() {
        let real = Scissor::paper_2015();
        let nominal = real.to_nominal();
        let target = Pose::<2>::new(300.0, 320.0);
        let it = iterate(
            &nominal,
            &target,
            truth(&real),
            IterationOptions {
                steps: 50,
                tolerance: Some(1e-6),
            },
        )
        .expect("runs");
        assert_eq!(it.stop, Stop::Tolerance);
        assert!(it.commands.len() < 10);
        assert_eq!(it.measured.len(), it.commands.len());
        assert!(*it.measured_errors().last().expect("measured") <= 1e-6);
    }

    #[test]
    fn a_perfect_machine_needs_no_correction() {
        let nominal = Scissor::paper_2015().to_nominal();
        let target = Pose::<2>::new(250.0, 300.0);
        let it = iterate(
            &nominal,
            &target,
            |q: &Command<2>| nominal.forward(q),
            IterationOptions::default(),
        )
        .expect("runs");
        assert!((it.command() - it.commands[0]).norm() < 1e-9);
    }
}

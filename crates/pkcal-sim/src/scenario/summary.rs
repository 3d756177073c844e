//! The paper's simulation summarised as it runs: what `pkcal simulate` prints (max, min,
//! mean and rms of the true errors) without keeping the targets, commands and errors of
//! every point, and in one pass over them.
//!
//! A path of 10⁶ points needs 64 MB for [`simulate`]'s series, a second pass for their
//! statistics and a third for the percentiles, none of which the table uses. Here each
//! point is simulated exactly as [`simulate`] does (the same instrument streams, the same
//! chunks, the same order of sums), so the summary has the same bits as
//! [`SimulationResult::summary`]; a failure anywhere is left to [`simulate`] to find and
//! name, so the error is its error too.

use pkcal_calib::{ErrorMoments, ErrorSummary, correct};
use pkcal_core::{Command, Mechanism, Pose, Scissor};

use super::{
    Axis, CHUNK, PathSpec, Scenario, SimulationError, SimulationResult, chunk_seed, run_point, simulate,
};
use crate::instrument::{Instrument, VirtualInstrument};
use crate::paths::line_point;
use crate::physical::PhysicalMachine;

// A statistics chunk holds whole simulation chunks, so both can be walked together.
const _: () = assert!(ErrorMoments::CHUNK % CHUNK == 0);

/// The summary of one path: [`PathResult`](super::PathResult) without its series and
/// percentiles.
#[derive(Debug, Clone, PartialEq)]
pub struct PathSummary {
    /// The path's name.
    pub name: String,
    /// The component reported for it.
    pub axis: Axis,
    /// Number of targets.
    pub points: usize,
    /// True error at the ideal command, µm.
    pub before_um: ErrorSummary,
    /// True error at the compensated command, µm.
    pub after_um: ErrorSummary,
}

/// The result of [`simulate_summary`].
#[derive(Debug, Clone, PartialEq)]
pub struct SimulationSummary {
    /// The scenario's name.
    pub scenario: String,
    /// Correction steps made per point.
    pub iterations: usize,
    /// The instrument used.
    pub instrument: Instrument,
    /// One summary per path, in the scenario's order.
    pub paths: Vec<PathSummary>,
}

impl SimulationResult {
    /// The summary of this result (what [`simulate_summary`] gives directly).
    #[must_use]
    pub fn summary(&self) -> SimulationSummary {
        let paths = self
            .paths
            .iter()
            .map(|p| PathSummary {
                name: p.name.clone(),
                axis: p.axis,
                points: p.targets.len(),
                before_um: p.before_um.summary(),
                after_um: p.after_um.summary(),
            })
            .collect();
        SimulationSummary {
            scenario: self.scenario.clone(),
            iterations: self.iterations,
            instrument: self.instrument,
            paths,
        }
    }
}

/// [`simulate`]`(scenario, iterations).summary()`, bit for bit, without storing the path
/// points: the targets are generated, checked, run and summed in one pass.
///
/// # Errors
/// Those of [`simulate`], which is run to find and name the failure when any point fails.
pub fn simulate_summary(
    scenario: &Scenario,
    iterations: usize,
) -> Result<SimulationSummary, SimulationError> {
    let paths: Option<Vec<PathSummary>> = scenario
        .paths
        .iter()
        .enumerate()
        .map(|(path, spec)| summarize_path(scenario, path, spec, iterations))
        .collect();
    match paths {
        Some(paths) => Ok(SimulationSummary {
            scenario: scenario.name.clone(),
            iterations,
            instrument: scenario.instrument,
            paths,
        }),
        None => simulate(scenario, iterations).map(|r| r.summary()),
    }
}

/// The moments of the errors before and after calibration.
type Pair = (ErrorMoments, ErrorMoments);

fn then(a: Pair, b: Pair) -> Pair {
    (a.0.then(b.0), a.1.then(b.1))
}

/// One path; `None` when a point fails (outside the workspace or in the kinematics).
fn summarize_path(
    scenario: &Scenario,
    path: usize,
    spec: &PathSpec,
    iterations: usize,
) -> Option<PathSummary> {
    let n = spec.points;
    let spans = (0..n)
        .step_by(ErrorMoments::CHUNK)
        .map(|s| s..(s + ErrorMoments::CHUNK).min(n));
    let stateful = scenario.unmodelled.backlash_mm.iter().any(|b| *b != 0.0);
    let parts: Vec<Pair> = if stateful || n <= CHUNK {
        // One machine and one instrument stream over the whole path, as `simulate`.
        let mut run = Run::new(scenario, spec, iterations, chunk_seed(scenario.seed, path, 0));
        let mut one = |span| {
            let mut moments = Pair::default();
            run.add(span, &mut moments).map(|()| moments)
        };
        spans.map(&mut one).collect::<Option<_>>()?
    } else {
        use rayon::prelude::*;
        let spans: Vec<_> = spans.collect();
        // Within a statistics chunk, one running sum over its simulation chunks.
        let chunked = |span: core::ops::Range<usize>| {
            let mut moments = Pair::default();
            for start in span.clone().step_by(CHUNK) {
                let seed = chunk_seed(scenario.seed, path, start / CHUNK);
                let mut run = Run::new(scenario, spec, iterations, seed);
                run.add(start..(start + CHUNK).min(span.end), &mut moments)?;
            }
            Some(moments)
        };
        spans.into_par_iter().map(chunked).collect::<Option<_>>()?
    };
    let (before, after) = parts.into_iter().reduce(then).unwrap_or_default();
    Some(PathSummary {
        name: spec.name.clone(),
        axis: spec.axis,
        points: n,
        before_um: before.summary().scaled(1e3),
        after_um: after.summary().scaled(1e3),
    })
}

/// Consecutive targets of one path on one physical machine and instrument stream.
struct Run<'a> {
    spec: &'a PathSpec,
    iterations: usize,
    real: &'a Scissor,
    nominal: Scissor,
    physical: PhysicalMachine,
    instrument: VirtualInstrument,
    /// Whether the targets may go through the batch kinematics (see [`Run::add_batched`]).
    batched: bool,
    buffers: Buffers,
}

/// The batched run's buffers, as structures of arrays for the batch kinematics.
#[derive(Default)]
struct Buffers {
    targets: Vec<Pose<2>>,
    ideal: Vec<Command<2>>,
    /// Commands d1, d2, mm.
    commands: [Vec<f64>; 2],
    /// Poses x, y reached, mm.
    poses: [Vec<f64>; 2],
    /// Poses reached at the ideal commands, mm.
    before: Vec<Pose<2>>,
}

impl<'a> Run<'a> {
    fn new(scenario: &'a Scenario, spec: &'a PathSpec, iterations: usize, seed: u64) -> Self {
        Self {
            spec,
            iterations,
            real: &scenario.machine,
            nominal: scenario.machine.to_nominal(),
            physical: PhysicalMachine::new(scenario.machine, scenario.unmodelled),
            instrument: VirtualInstrument::new(scenario.instrument, seed),
            batched: scenario.unmodelled.is_none() && iterations <= 1,
            buffers: Buffers::default(),
        }
    }

    /// Adds the errors of targets `span`, in order, to `moments`.
    fn add(&mut self, span: core::ops::Range<usize>, moments: &mut Pair) -> Option<()> {
        if self.batched {
            return self.add_batched(span, moments);
        }
        for index in span {
            let target = target(self.spec, index);
            self.nominal.check_pose(&target).ok()?;
            let models = (&self.nominal, self.real);
            let (_, before, after) = run_point(
                models,
                &mut self.physical,
                &mut self.instrument,
                &target,
                self.iterations,
            )
            .ok()?;
            moments.0.push(&(before - target));
            moments.1.push(&(after - target));
        }
        Some(())
    }

    /// [`Run::add`] with the forward kinematics of all targets at once, for a machine
    /// without unmodelled errors (its pose is the model's forward kinematics, and it has no
    /// state) and at most one correction: then each point's instrument readings come in the
    /// same order as [`run_point`] takes them, and its results are the same bits. The
    /// order of the checks differs, which only matters for a failure, which
    /// [`simulate_summary`] leaves to [`simulate`].
    fn add_batched(&mut self, span: core::ops::Range<usize>, moments: &mut Pair) -> Option<()> {
        self.ideal_commands(span)?;
        if self.iterations == 1 {
            self.forward()?;
            let b = &mut self.buffers;
            b.before.clear();
            for (i, ideal) in b.ideal.iter().enumerate() {
                let truth = Pose::<2>::new(b.poses[0][i], b.poses[1][i]);
                b.before.push(truth);
                let command = Command::<2>::new(b.commands[0][i], b.commands[1][i]);
                let next = correct(&self.nominal, ideal, &command, &self.instrument.measure(&truth)).ok()?;
                (b.commands[0][i], b.commands[1][i]) = (next.x, next.y);
            }
            self.forward()?;
        } else {
            // No correction: the command is the ideal one, before and after alike.
            self.forward()?;
            let b = &mut self.buffers;
            b.before.clear();
            b.before
                .extend((0..b.ideal.len()).map(|i| Pose::<2>::new(b.poses[0][i], b.poses[1][i])));
        }
        let b = &self.buffers;
        for (i, (target, before)) in b.targets.iter().zip(&b.before).enumerate() {
            moments.0.push(&(before - target));
            moments
                .1
                .push(&(Pose::<2>::new(b.poses[0][i], b.poses[1][i]) - target));
        }
        Some(())
    }

    /// Fills the targets of `span`, their ideal commands, and the commands to run (those).
    fn ideal_commands(&mut self, span: core::ops::Range<usize>) -> Option<()> {
        let b = &mut self.buffers;
        b.targets.clear();
        b.ideal.clear();
        for index in span {
            let target = target(self.spec, index);
            self.nominal.check_pose(&target).ok()?;
            b.ideal.push(self.nominal.ideal_inverse(&target).ok()?);
            b.targets.push(target);
        }
        for (k, commands) in b.commands.iter_mut().enumerate() {
            commands.clear();
            commands.extend(b.ideal.iter().map(|q| q[k]));
        }
        Some(())
    }

    /// The real machine's poses at the commands, after checking them against its limits.
    fn forward(&mut self) -> Option<()> {
        let b = &mut self.buffers;
        let n = b.commands[0].len();
        for i in 0..n {
            let q = Command::<2>::new(b.commands[0][i], b.commands[1][i]);
            self.real.check_command(&q).ok()?;
        }
        for poses in &mut b.poses {
            poses.resize(n, 0.0);
        }
        let [d1, d2] = &b.commands;
        let [x, y] = &mut b.poses;
        pkcal_core::batch::forward(self.real, [d1, d2], [x, y]).ok()
    }
}

/// Target `index` of the path, as [`PathSpec::targets`] computes it.
fn target(spec: &PathSpec, index: usize) -> Pose<2> {
    if spec.points == 1 {
        spec.from
    } else {
        line_point(&spec.from, &spec.to, index, spec.points)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physical::Unmodelled;

    /// Every number of a summary, as bits (so that −0 and 0, or two NaNs, are told apart).
    fn bits(s: &SimulationSummary) -> Vec<u64> {
        let component = |c: &pkcal_calib::ComponentSummary| [c.max, c.min, c.mean, c.rms];
        let error = |e: &ErrorSummary| [component(&e.x), component(&e.y), component(&e.norm)];
        s.paths
            .iter()
            .flat_map(|p| [error(&p.before_um), error(&p.after_um)])
            .flatten()
            .flatten()
            .map(f64::to_bits)
            .collect()
    }

    fn same_as_simulate(scenario: &Scenario, iterations: usize) {
        let full = simulate(scenario, iterations).expect("runs").summary();
        let streamed = simulate_summary(scenario, iterations).expect("runs");
        assert_eq!(streamed, full);
        assert_eq!(bits(&streamed), bits(&full));
    }

    /// The paper's scenario with its paths `points` long.
    fn scenario(points: [usize; 2], noise_um: f64) -> Scenario {
        let mut s = Scenario::paper_2015();
        s.instrument = Instrument { noise_um, repeats: 2 };
        for (path, n) in s.paths.iter_mut().zip(points) {
            path.points = n;
        }
        s
    }

    #[test]
    fn the_summary_equals_the_full_run_bit_for_bit() {
        same_as_simulate(&Scenario::paper_2015(), 1);
        let c = ErrorMoments::CHUNK;
        // Across the simulation's chunks (4096) and the statistics' (16384), not multiples.
        for (points, noise, iterations) in [
            ([1, 2], 0.0, 1),
            ([CHUNK, CHUNK + 1], 3.0, 1),
            ([c + 1, 3 * c - 5], 3.0, 2),
            ([50_001, 7], 0.5, 0),
        ] {
            same_as_simulate(&scenario(points, noise), iterations);
        }
    }

    #[test]
    fn stateful_and_unmodelled_machines_summarise_the_same() {
        let mut s = scenario([2 * ErrorMoments::CHUNK + 3, 100], 2.0);
        s.unmodelled = Unmodelled {
            backlash_mm: [0.02, 0.03],
            sag_mm: 0.05,
            thermal_delta_t: 5.0,
            thermal_alpha: 1.2e-5,
            straightness_amplitude_mm: 0.01,
            straightness_wavelength_mm: 250.0,
        };
        same_as_simulate(&s, 1);
        s.unmodelled.backlash_mm = [0.0; 2];
        same_as_simulate(&s, 2);
    }

    #[test]
    fn a_failure_is_simulates_failure() {
        // Outside the workspace, in the second path of a long run.
        let mut s = scenario([30_000, 41], 0.0);
        s.paths[1].to = Pose::<2>::new(350.0, 590.0);
        let expected = simulate(&s, 1).expect_err("outside");
        assert!(matches!(expected, SimulationError::OutsideWorkspace { .. }));
        assert_eq!(simulate_summary(&s, 1).expect_err("outside"), expected);
        // A real machine whose links cannot close somewhere on a path inside the nominal
        // workspace: a kinematics failure, named with its point.
        let mut s = scenario([20_000, 41], 0.0);
        let mut e = s.machine.errors().to_array();
        e[7] = -60.0;
        s.machine = s.machine.with_params(&e);
        let expected = simulate(&s, 1).expect_err("cannot assemble");
        assert!(
            matches!(expected, SimulationError::Kinematics { .. }),
            "{expected:?}"
        );
        assert_eq!(simulate_summary(&s, 1).expect_err("cannot assemble"), expected);
    }
}

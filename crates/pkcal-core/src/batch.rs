//! Batch kinematics over slices (structure of arrays): no allocation per pose, and with
//! the `parallel` feature the same kernels split over rayon's threads in fixed chunks.
//! Every batch result is bit-identical to the scalar calls, pose by pose.

use crate::compensation::{CompensationError, ErrorField, Outside, compensate as compensate_one};
#[cfg(not(feature = "std"))]
use crate::prelude::*;
use crate::{KinematicsError, Mechanism};

/// A failure of one pose of a batch.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("pose {index}: {source}")]
pub struct BatchError<E: core::error::Error + 'static> {
    /// Index of the pose in the batch, from 0.
    pub index: usize,
    /// The failure.
    #[source]
    pub source: E,
}

/// Panics unless every slice has the length of the first input.
fn check_lengths<const A: usize, const B: usize>(inputs: &[&[f64]; A], outputs: &[&mut [f64]; B]) {
    let n = inputs.first().map_or(0, |s| s.len());
    let lengths: Vec<usize> = inputs
        .iter()
        .map(|s| s.len())
        .chain(outputs.iter().map(|s| s.len()))
        .collect();
    assert!(
        lengths.iter().all(|l| *l == n),
        "batch slices must have one length, got {lengths:?}"
    );
}

/// Poses per parallel task: large enough to amortise the scheduling, small enough to
/// balance two cores.
pub const CHUNK: usize = 4096;

/// Runs `one` on element `index` of every input slice, writing element `index` of every
/// output slice, for every index in order; stops at the first failure.
#[inline]
fn each<const A: usize, const B: usize, E: core::error::Error + 'static>(
    inputs: &[&[f64]; A],
    outputs: &mut [&mut [f64]; B],
    mut one: impl FnMut(nalgebra::SVector<f64, A>) -> Result<nalgebra::SVector<f64, B>, E>,
) -> Result<(), BatchError<E>> {
    check_lengths(inputs, outputs);
    for index in 0..inputs.first().map_or(0, |s| s.len()) {
        let v = nalgebra::SVector::<f64, A>::from_fn(|k, _| inputs[k][index]);
        let w = one(v).map_err(|source| BatchError { index, source })?;
        for (out, value) in outputs.iter_mut().zip(w.iter()) {
            out[index] = *value;
        }
    }
    Ok(())
}

/// Splits the slices into chunks of [`CHUNK`] elements and runs `chunk` on them over
/// rayon's threads; the failure of lowest index, with its index in the whole batch.
#[cfg(feature = "parallel")]
fn par_each<const A: usize, const B: usize, E: core::error::Error + Send + 'static>(
    inputs: &[&[f64]; A],
    outputs: [&mut [f64]; B],
    chunk: impl Fn(&[&[f64]; A], &mut [&mut [f64]; B]) -> Result<(), BatchError<E>> + Sync,
) -> Result<(), BatchError<E>> {
    use rayon::prelude::*;
    check_lengths(inputs, &outputs);
    let n = inputs.first().map_or(0, |s| s.len());
    // Per chunk: its start and its output slices.
    let mut tasks: Vec<(usize, Vec<&mut [f64]>)> = (0..n.div_ceil(CHUNK))
        .map(|c| (c * CHUNK, Vec::with_capacity(B)))
        .collect();
    for out in outputs {
        for ((_, slices), piece) in tasks.iter_mut().zip(out.chunks_mut(CHUNK)) {
            slices.push(piece);
        }
    }
    let results: Vec<Result<(), BatchError<E>>> = tasks
        .into_par_iter()
        .map(|(start, slices)| {
            let end = (start + CHUNK).min(n);
            let ins: [&[f64]; A] = core::array::from_fn(|k| &inputs[k][start..end]);
            let mut outs: [&mut [f64]; B] = slices
                .try_into()
                .unwrap_or_else(|_| unreachable!("one slice per output"));
            chunk(&ins, &mut outs).map_err(|e| BatchError {
                index: start + e.index,
                source: e.source,
            })
        })
        .collect();
    results.into_iter().collect()
}

/// Ideal inverse kinematics of poses (M coordinate slices) into commands (N actuator
/// slices).
///
/// # Errors
/// The first failing pose, by index.
///
/// # Panics
/// When the slices differ in length (a programming error).
pub fn ideal_inverse<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mechanism: &Mech,
    poses: [&[f64]; M],
    mut commands: [&mut [f64]; N],
) -> Result<(), BatchError<KinematicsError>> {
    each(&poses, &mut commands, |p| mechanism.ideal_inverse(&p))
}

/// [`ideal_inverse`] over rayon's threads, in chunks of [`CHUNK`] poses.
///
/// # Errors
/// The failing pose of lowest index.
///
/// # Panics
/// When the slices differ in length (a programming error).
#[cfg(feature = "parallel")]
pub fn par_ideal_inverse<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mechanism: &Mech,
    poses: [&[f64]; M],
    commands: [&mut [f64]; N],
) -> Result<(), BatchError<KinematicsError>> {
    par_each(&poses, commands, |i, o| {
        each(i, o, |p| mechanism.ideal_inverse(&p))
    })
}

/// Real forward kinematics of commands (N actuator slices) into poses (M coordinate
/// slices): [`Mechanism::forward_batch`], the mechanism's batch kernel (the scalar loop,
/// or a lane-parallel kernel with the same bits, as the scissor's).
///
/// # Errors
/// The first failing command, by index.
///
/// # Panics
/// When the slices differ in length (a programming error).
pub fn forward<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mechanism: &Mech,
    commands: [&[f64]; N],
    poses: [&mut [f64]; M],
) -> Result<(), BatchError<KinematicsError>> {
    mechanism.forward_batch(commands, poses)
}

/// [`forward`] over rayon's threads, in chunks of [`CHUNK`] commands.
///
/// # Errors
/// The failing command of lowest index.
///
/// # Panics
/// When the slices differ in length (a programming error).
#[cfg(feature = "parallel")]
pub fn par_forward<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mechanism: &Mech,
    commands: [&[f64]; N],
    poses: [&mut [f64]; M],
) -> Result<(), BatchError<KinematicsError>> {
    par_each(&commands, poses, |i, o| {
        mechanism.forward_batch(*i, o.each_mut().map(|s| &mut **s))
    })
}

/// Real forward kinematics of commands given row by row into poses row by row:
/// [`Mechanism::forward_rows`], the layout of a row-major (n, N) array (NumPy's, C's):
/// `commands` holds n·N values (N a row), `poses` receives n·M (M a row).
///
/// # Errors
/// The first failing command, by row index.
///
/// # Panics
/// When the lengths are not n·N and n·M for one n (a programming error).
pub fn forward_rows<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mechanism: &Mech,
    commands: &[f64],
    poses: &mut [f64],
) -> Result<(), BatchError<KinematicsError>> {
    mechanism.forward_rows(commands, poses)
}

/// [`forward_rows`] over rayon's threads, in chunks of [`CHUNK`] rows.
///
/// # Errors
/// The failing command of lowest row index.
///
/// # Panics
/// When the lengths are not n·N and n·M for one n (a programming error).
#[cfg(feature = "parallel")]
pub fn par_forward_rows<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mechanism: &Mech,
    commands: &[f64],
    poses: &mut [f64],
) -> Result<(), BatchError<KinematicsError>> {
    use rayon::prelude::*;
    check_rows::<N, M>(commands.len(), poses.len());
    let results: Vec<Result<(), BatchError<KinematicsError>>> = commands
        .par_chunks(CHUNK * N)
        .zip(poses.par_chunks_mut(CHUNK * M))
        .enumerate()
        .map(|(c, (ins, outs))| {
            mechanism.forward_rows(ins, outs).map_err(|e| BatchError {
                index: c * CHUNK + e.index,
                source: e.source,
            })
        })
        .collect();
    results.into_iter().collect()
}

/// Compensation of targets (M coordinate slices) into commands (N actuator slices) with a
/// map (see [`crate::compensation::compensate`]).
///
/// # Errors
/// The first failing target, by index.
///
/// # Panics
/// When the slices differ in length (a programming error).
pub fn compensate<Mech, F, const N: usize, const M: usize>(
    model: &Mech,
    field: &F,
    outside: Outside,
    targets: [&[f64]; M],
    mut commands: [&mut [f64]; N],
) -> Result<(), BatchError<CompensationError>>
where
    Mech: Mechanism<N, M>,
    F: ErrorField<M> + ?Sized,
{
    each(&targets, &mut commands, |p| {
        compensate_one(model, field, &p, outside)
    })
}

/// [`compensate`] over rayon's threads, in chunks of [`CHUNK`] targets.
///
/// # Errors
/// The failing target of lowest index.
///
/// # Panics
/// When the slices differ in length (a programming error).
#[cfg(feature = "parallel")]
pub fn par_compensate<Mech, F, const N: usize, const M: usize>(
    model: &Mech,
    field: &F,
    outside: Outside,
    targets: [&[f64]; M],
    commands: [&mut [f64]; N],
) -> Result<(), BatchError<CompensationError>>
where
    Mech: Mechanism<N, M>,
    F: ErrorField<M> + ?Sized,
{
    par_each(&targets, commands, |i, o| {
        each(i, o, |p| compensate_one(model, field, &p, outside))
    })
}

/// The scalar loop of [`Mechanism::forward_batch`]: [`Mechanism::forward`] pose after pose.
pub(crate) fn forward_each<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mechanism: &Mech,
    commands: [&[f64]; N],
    mut poses: [&mut [f64]; M],
) -> Result<(), BatchError<KinematicsError>> {
    each(&commands, &mut poses, |q| mechanism.forward(&q))
}

/// The scalar loop of [`Mechanism::forward_rows`]: [`Mechanism::forward`] row after row.
pub(crate) fn forward_rows_each<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mechanism: &Mech,
    commands: &[f64],
    poses: &mut [f64],
) -> Result<(), BatchError<KinematicsError>> {
    check_rows::<N, M>(commands.len(), poses.len());
    let rows = commands.chunks_exact(N).zip(poses.chunks_exact_mut(M));
    for (index, (q, p)) in rows.enumerate() {
        let pose = mechanism
            .forward(&nalgebra::SVector::<f64, N>::from_column_slice(q))
            .map_err(|source| BatchError { index, source })?;
        p.copy_from_slice(pose.as_slice());
    }
    Ok(())
}

/// Panics unless `inputs` and `outputs` values are n rows of N and of M values.
pub(crate) fn check_rows<const N: usize, const M: usize>(inputs: usize, outputs: usize) {
    const { assert!(N > 0 && M > 0, "a mechanism has actuators and pose coordinates") };
    assert!(
        inputs % N == 0 && outputs % M == 0 && inputs / N == outputs / M,
        "batch rows: {inputs} input values in rows of {N} and {outputs} output values in rows of {M} are not one number of rows"
    );
}

/// The outcome of a forward batch: the bits of the poses before the first failure (row by
/// row), and that failure's index and error (its `Debug` form, which prints every field).
#[cfg(any(test, feature = "testing"))]
type Outcome = (Vec<u64>, Option<(usize, String)>);

/// Asserts that every forward batch entry point ([`Mechanism::forward_batch`],
/// [`Mechanism::forward_rows`], [`forward`], [`forward_rows`], and with `parallel`
/// [`par_forward`], [`par_forward_rows`]) gives on `commands` what the scalar loop of
/// [`Mechanism::forward`] gives: the same bits for every pose before the first failure, and
/// the same first failure (index and error). For the conformance suite (`testing`).
///
/// # Panics
/// On the first entry point that differs, naming it, `what` and the batch size.
#[cfg(any(test, feature = "testing"))]
pub fn assert_forward_batches_equal_scalar<Mech: Mechanism<N, M>, const N: usize, const M: usize>(
    mechanism: &Mech,
    commands: &[crate::Command<N>],
    what: &str,
) {
    let n = commands.len();
    let mut expected: Outcome = (Vec::new(), None);
    for (index, q) in commands.iter().enumerate() {
        match mechanism.forward(q) {
            Ok(p) => expected.0.extend(p.iter().map(|v| v.to_bits())),
            Err(e) => {
                expected.1 = Some((index, format!("{e:?}")));
                break;
            }
        }
    }
    let columns: [Vec<f64>; N] = core::array::from_fn(|k| commands.iter().map(|q| q[k]).collect());
    let rows: Vec<f64> = commands.iter().flat_map(|q| q.iter().copied()).collect();
    let ins: [&[f64]; N] = core::array::from_fn(|k| columns[k].as_slice());
    let mut outs: [Vec<f64>; M] = core::array::from_fn(|_| vec![0.0; n]);
    let mut out_rows = vec![0.0; n * M];
    let mut got: Vec<(&str, Outcome)> = Vec::new();
    let r = mechanism.forward_batch(ins, outs.each_mut().map(Vec::as_mut_slice));
    got.push(("Mechanism::forward_batch", column_outcome(r, n, &outs)));
    let r = forward(mechanism, ins, outs.each_mut().map(Vec::as_mut_slice));
    got.push(("batch::forward", column_outcome(r, n, &outs)));
    let r = mechanism.forward_rows(&rows, &mut out_rows);
    got.push(("Mechanism::forward_rows", row_outcome::<M>(r, n, &out_rows)));
    let r = forward_rows(mechanism, &rows, &mut out_rows);
    got.push(("batch::forward_rows", row_outcome::<M>(r, n, &out_rows)));
    #[cfg(feature = "parallel")]
    {
        let r = par_forward(mechanism, ins, outs.each_mut().map(Vec::as_mut_slice));
        got.push(("batch::par_forward", column_outcome(r, n, &outs)));
        let r = par_forward_rows(mechanism, &rows, &mut out_rows);
        got.push(("batch::par_forward_rows", row_outcome::<M>(r, n, &out_rows)));
    }
    for (name, outcome) in got {
        assert_eq!(
            outcome.1, expected.1,
            "{what}, n = {n}: {name}: the first failure differs from the scalar loop's"
        );
        assert!(
            outcome.0 == expected.0,
            "{what}, n = {n}: {name}: the poses differ from the scalar calls' bits"
        );
    }
}

#[cfg(any(test, feature = "testing"))]
fn column_outcome<const M: usize>(
    result: Result<(), BatchError<KinematicsError>>,
    n: usize,
    outs: &[Vec<f64>; M],
) -> Outcome {
    let failure = result.err().map(|e| (e.index, format!("{:?}", e.source)));
    let upto = failure.as_ref().map_or(n, |f| f.0);
    let bits = (0..upto)
        .flat_map(|i| outs.iter().map(move |c| c[i].to_bits()))
        .collect();
    (bits, failure)
}

#[cfg(any(test, feature = "testing"))]
fn row_outcome<const M: usize>(
    result: Result<(), BatchError<KinematicsError>>,
    n: usize,
    out: &[f64],
) -> Outcome {
    let failure = result.err().map(|e| (e.index, format!("{:?}", e.source)));
    let upto = failure.as_ref().map_or(n, |f| f.0);
    (out[..upto * M].iter().map(|v| v.to_bits()).collect(), failure)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BicubicField, Pose, Scissor};

    fn poses(n: usize) -> (Vec<f64>, Vec<f64>) {
        // A deterministic spread over [150, 550] × [200, 400] (a Weyl sequence).
        let xs = (0..n)
            .map(|k| 150.0 + 400.0 * ((k as f64 * 0.618_033_988_75) % 1.0))
            .collect();
        let ys = (0..n)
            .map(|k| 200.0 + 200.0 * ((k as f64 * 0.414_213_562_37) % 1.0))
            .collect();
        (xs, ys)
    }

    fn field() -> BicubicField {
        let xs: Vec<f64> = (0..9).map(|i| 140.0 + 52.5 * f64::from(i)).collect();
        let ys: Vec<f64> = (0..6).map(|j| 190.0 + 44.0 * f64::from(j)).collect();
        let mut nodes = Vec::new();
        for y in &ys {
            for x in &xs {
                nodes.push([
                    [1e-3 * x.sin(), 1e-5 * y, 0.0, 0.0],
                    [3.7 + 1e-4 * x, 0.0, 0.0, 0.0],
                ]);
            }
        }
        BicubicField::new(xs, ys, nodes).expect("valid")
    }

    #[test]
    fn batches_equal_the_scalar_calls_bit_for_bit() {
        let m = Scissor::paper_2015();
        let (x, y) = poses(10_000);
        let (mut d1, mut d2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        ideal_inverse(&m, [&x, &y], [&mut d1, &mut d2]).expect("inside");
        let (mut fx, mut fy) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        forward(&m, [&d1, &d2], [&mut fx, &mut fy]).expect("assembles");
        let f = field();
        let (mut c1, mut c2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        compensate(&m.to_nominal(), &f, Outside::Refuse, [&x, &y], [&mut c1, &mut c2]).expect("inside");
        for k in 0..x.len() {
            let p = Pose::<2>::new(x[k], y[k]);
            let q = m.ideal_inverse(&p).expect("inside");
            assert_eq!((d1[k].to_bits(), d2[k].to_bits()), (q.x.to_bits(), q.y.to_bits()));
            let r = m.forward(&q).expect("fk");
            assert_eq!((fx[k].to_bits(), fy[k].to_bits()), (r.x.to_bits(), r.y.to_bits()));
            let c = compensate_one(&m.to_nominal(), &f, &p, Outside::Refuse).expect("inside");
            assert_eq!((c1[k].to_bits(), c2[k].to_bits()), (c.x.to_bits(), c.y.to_bits()));
        }
        #[cfg(feature = "parallel")]
        {
            let (mut p1, mut p2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
            par_ideal_inverse(&m, [&x, &y], [&mut p1, &mut p2]).expect("inside");
            assert_eq!(p1, d1);
            assert_eq!(p2, d2);
            par_forward(&m, [&d1, &d2], [&mut p1, &mut p2]).expect("fk");
            assert_eq!((&p1, &p2), (&fx, &fy));
            par_compensate(&m.to_nominal(), &f, Outside::Refuse, [&x, &y], [&mut p1, &mut p2])
                .expect("inside");
            assert_eq!((&p1, &p2), (&c1, &c2));
        }
    }

    #[test]
    fn the_first_failure_is_reported_by_index() {
        let m = Scissor::paper_2015();
        let x = vec![300.0; 10_000];
        let mut y = vec![300.0; 10_000];
        y[7000] = f64::NAN;
        let (mut a, mut b) = (vec![0.0; 10_000], vec![0.0; 10_000]);
        let mut xx = x.clone();
        xx[9000] = 700.0;
        xx[5000] = 650.0;
        let e = ideal_inverse(&m, [&xx, &y], [&mut a, &mut b]).expect_err("out of reach");
        assert_eq!(e.index, 5000);
        #[cfg(feature = "parallel")]
        assert_eq!(
            par_ideal_inverse(&m, [&xx, &y], [&mut a, &mut b])
                .expect_err("out")
                .index,
            5000
        );
    }
}

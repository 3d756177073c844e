//! Batch kinematics over slices (structure of arrays): no allocation per pose, and with
//! the `parallel` feature the same kernels split over rayon's threads in fixed chunks.
//! Every batch result is bit-identical to the scalar calls, pose by pose.

use crate::compensation::{CompensationError, ErrorField, Outside, compensate as compensate_one};
use crate::{Command, KinematicsError, Mechanism, Pose};

/// A failure of one pose of a batch.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("pose {index}: {source}")]
pub struct BatchError<E: std::error::Error + 'static> {
    /// Index of the pose in the batch, from 0.
    pub index: usize,
    /// The failure.
    #[source]
    pub source: E,
}

fn check_lengths(a: usize, b: usize, c: usize, d: usize) {
    assert!(
        a == b && b == c && c == d,
        "batch slices must have one length, got {a}, {b}, {c}, {d}"
    );
}

/// Poses per parallel task: large enough to amortise the scheduling, small enough to
/// balance two cores.
pub const CHUNK: usize = 4096;

macro_rules! kernel {
    ($name:ident, $par:ident, $doc:literal, $err:ty, |$m:ident, $a:ident, $b:ident| $body:expr) => {
        #[doc = $doc]
        ///
        /// # Errors
        /// The first failing pose, by index.
        ///
        /// # Panics
        /// When the slices differ in length (a programming error).
        pub fn $name<Mech: Mechanism<2, 2>>(
            $m: &Mech,
            in_a: &[f64],
            in_b: &[f64],
            out_a: &mut [f64],
            out_b: &mut [f64],
        ) -> Result<(), BatchError<$err>> {
            check_lengths(in_a.len(), in_b.len(), out_a.len(), out_b.len());
            for index in 0..in_a.len() {
                let ($a, $b) = (in_a[index], in_b[index]);
                let r: Result<(f64, f64), $err> = $body;
                let (u, v) = r.map_err(|source| BatchError { index, source })?;
                out_a[index] = u;
                out_b[index] = v;
            }
            Ok(())
        }

        #[cfg(feature = "parallel")]
        #[doc = concat!("[`", stringify!($name), "`] over rayon's threads, in chunks of [`CHUNK`] poses.")]
        ///
        /// # Errors
        /// The failing pose of lowest index.
        ///
        /// # Panics
        /// When the slices differ in length (a programming error).
        pub fn $par<Mech: Mechanism<2, 2>>(
            $m: &Mech,
            in_a: &[f64],
            in_b: &[f64],
            out_a: &mut [f64],
            out_b: &mut [f64],
        ) -> Result<(), BatchError<$err>> {
            use rayon::prelude::*;
            check_lengths(in_a.len(), in_b.len(), out_a.len(), out_b.len());
            let results: Vec<Result<(), BatchError<$err>>> = out_a
                .par_chunks_mut(CHUNK)
                .zip(out_b.par_chunks_mut(CHUNK))
                .enumerate()
                .map(|(c, (oa, ob))| {
                    let start = c * CHUNK;
                    let end = start + oa.len();
                    $name($m, &in_a[start..end], &in_b[start..end], oa, ob).map_err(|e| BatchError {
                        index: start + e.index,
                        source: e.source,
                    })
                })
                .collect();
            results.into_iter().collect()
        }
    };
}

kernel!(
    ideal_inverse,
    par_ideal_inverse,
    "Ideal inverse kinematics of poses (x, y) into commands (d1, d2).",
    KinematicsError,
    |m, x, y| m.ideal_inverse(&Pose::<2>::new(x, y)).map(|q| (q.x, q.y))
);

kernel!(
    forward,
    par_forward,
    "Real forward kinematics of commands (d1, d2) into poses (x, y).",
    KinematicsError,
    |m, d1, d2| m.forward(&Command::<2>::new(d1, d2)).map(|p| (p.x, p.y))
);

/// Compensation of targets (x, y) into commands (d1, d2) with a map (see
/// [`crate::compensation::compensate`]).
///
/// # Errors
/// The first failing target, by index.
///
/// # Panics
/// When the slices differ in length (a programming error).
pub fn compensate<Mech: Mechanism<2, 2>, F: ErrorField + ?Sized>(
    model: &Mech,
    field: &F,
    outside: Outside,
    x: &[f64],
    y: &[f64],
    d1: &mut [f64],
    d2: &mut [f64],
) -> Result<(), BatchError<CompensationError>> {
    check_lengths(x.len(), y.len(), d1.len(), d2.len());
    for index in 0..x.len() {
        let q = compensate_one(model, field, &Pose::<2>::new(x[index], y[index]), outside)
            .map_err(|source| BatchError { index, source })?;
        d1[index] = q.x;
        d2[index] = q.y;
    }
    Ok(())
}

/// [`compensate`] over rayon's threads, in chunks of [`CHUNK`] targets.
///
/// # Errors
/// The failing target of lowest index.
///
/// # Panics
/// When the slices differ in length (a programming error).
#[cfg(feature = "parallel")]
pub fn par_compensate<Mech: Mechanism<2, 2>, F: ErrorField + ?Sized>(
    model: &Mech,
    field: &F,
    outside: Outside,
    x: &[f64],
    y: &[f64],
    d1: &mut [f64],
    d2: &mut [f64],
) -> Result<(), BatchError<CompensationError>> {
    use rayon::prelude::*;
    check_lengths(x.len(), y.len(), d1.len(), d2.len());
    let results: Vec<Result<(), BatchError<CompensationError>>> = d1
        .par_chunks_mut(CHUNK)
        .zip(d2.par_chunks_mut(CHUNK))
        .enumerate()
        .map(|(c, (a, b))| {
            let start = c * CHUNK;
            let end = start + a.len();
            compensate(model, field, outside, &x[start..end], &y[start..end], a, b).map_err(|e| BatchError {
                index: start + e.index,
                source: e.source,
            })
        })
        .collect();
    results.into_iter().collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{BicubicField, Scissor};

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
        ideal_inverse(&m, &x, &y, &mut d1, &mut d2).expect("inside");
        let (mut fx, mut fy) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        forward(&m, &d1, &d2, &mut fx, &mut fy).expect("assembles");
        let f = field();
        let (mut c1, mut c2) = (vec![0.0; x.len()], vec![0.0; x.len()]);
        compensate(&m.to_nominal(), &f, Outside::Refuse, &x, &y, &mut c1, &mut c2).expect("inside");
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
            par_ideal_inverse(&m, &x, &y, &mut p1, &mut p2).expect("inside");
            assert_eq!(p1, d1);
            assert_eq!(p2, d2);
            par_forward(&m, &d1, &d2, &mut p1, &mut p2).expect("fk");
            assert_eq!((&p1, &p2), (&fx, &fy));
            par_compensate(&m.to_nominal(), &f, Outside::Refuse, &x, &y, &mut p1, &mut p2).expect("inside");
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
        let e = ideal_inverse(&m, &xx, &y, &mut a, &mut b).expect_err("out of reach");
        assert_eq!(e.index, 5000);
        #[cfg(feature = "parallel")]
        assert_eq!(
            par_ideal_inverse(&m, &xx, &y, &mut a, &mut b)
                .expect_err("out")
                .index,
            5000
        );
    }
}

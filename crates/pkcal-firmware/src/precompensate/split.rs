//! Splitting a move into 2ᵏ equal pieces until every piece's told chord passes within the
//! tolerance of the image of its intended midpoint.

use super::{Buffers, Options, Route};
use crate::GcodeErrorKind;

pub(super) fn lerp(a: [f64; 3], b: [f64; 3], t: f64) -> [f64; 3] {
    core::array::from_fn(|i| a[i] + (b[i] - a[i]) * t)
}

pub(super) fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum::<f64>().sqrt()
}

/// The told points of 2ᵏ equal pieces from `start` to `end` (intended), with k the
/// smallest that meets the tolerance, left in `bufs.told`; `told[0]` is the told start.
/// The limits are checked at `end` first, then at the other ends of the pieces (the
/// points the firmware is sent to; `start` was checked as the end of the move before);
/// the midpoints, which only measure a piece's deviation, are mapped, not checked.
pub(super) fn split(
    start: [f64; 3],
    end: [f64; 3],
    told_start: [f64; 3],
    options: &Options,
    route: &mut impl Route,
    bufs: &mut Buffers,
) -> Result<(), GcodeErrorKind> {
    route.check(end)?;
    let Buffers { told, mids, next, .. } = bufs;
    told.clear();
    told.push(told_start);
    told.push(route.told(end)?);
    loop {
        let n = told.len() - 1;
        mids.clear();
        let mut worst = 0.0f64;
        for k in 0..n {
            let mid = route.told(lerp(start, end, (k as f64 + 0.5) / n as f64))?;
            worst = worst.max(distance(mid, lerp(told[k], told[k + 1], 0.5)));
            mids.push(mid);
        }
        if worst <= options.tolerance {
            for k in 1..n {
                route.check(lerp(start, end, k as f64 / n as f64))?;
            }
            return Ok(());
        }
        if 2 * n > options.max_pieces {
            return Err(GcodeErrorKind::Tolerance {
                pieces: n,
                deviation_um: worst * 1e3,
                tolerance_um: options.tolerance * 1e3,
            });
        }
        next.clear();
        for k in 0..n {
            next.push(told[k]);
            next.push(mids[k]);
        }
        next.push(told[n]);
        core::mem::swap(told, next);
    }
}

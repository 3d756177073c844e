//! Exact quantiles of large sets without copying them.
//!
//! Written here because the selection it needs (an exact order statistic of values computed
//! on the fly, with only the top few per cent copied) is not what `select_nth_unstable` or
//! the statistics crates offer: they want the whole set in a mutable buffer. A simulation of
//! 10⁶ path points asks for six 95th percentiles; copying and selecting all of them was a
//! quarter of its run time.

use core::cmp::Ordering;

/// Below this many values the whole set is copied and selected.
const SAMPLED_FROM: usize = 4096;
/// Values in the sample that places the threshold.
const SAMPLE: usize = 1024;
/// How many standard deviations of the sample quantile the threshold sits below `q`.
const MARGIN_SIGMAS: f64 = 4.0;

/// The q-quantile (0 ≤ q ≤ 1) of each of the K values of `values` over non-empty `items`,
/// interpolated linearly between order statistics (ordered by `f64::total_cmp`).
///
/// Exact for every input: a strided sample places a threshold below each quantile, and one
/// pass copies only the values at or above it. Where a threshold turns out to lie above its
/// quantile (an unrepresentative sample), that component's whole set is selected instead.
pub(super) fn quantiles_by<T: Sync, const K: usize>(
    items: &[T],
    q: f64,
    values: impl Fn(&T) -> [f64; K] + Sync,
) -> [f64; K] {
    let n = items.len();
    let pos = q * (n - 1) as f64;
    let rank = pos.floor() as usize;
    let fraction = pos - rank as f64;
    let mut tops = if n >= SAMPLED_FROM {
        at_or_above_thresholds(items, q, n - rank, &values)
    } else {
        [const { None }; K]
    };
    core::array::from_fn(|k| match tops[k].as_mut() {
        Some(top) => {
            let offset = rank - (n - top.len());
            interpolate(top, offset, fraction)
        }
        None => {
            let mut all: Vec<f64> = items.iter().map(|item| values(item)[k]).collect();
            interpolate(&mut all, rank, fraction)
        }
    })
}

/// Per component, the values at or above a threshold taken from a sample, where there are
/// at least `needed` of them (so that they hold every order statistic from rank
/// n − `needed` up).
fn at_or_above_thresholds<T: Sync, const K: usize>(
    items: &[T],
    q: f64,
    needed: usize,
    values: &(impl Fn(&T) -> [f64; K] + Sync),
) -> [Option<Vec<f64>>; K] {
    let thresholds = sample_thresholds(items, q, values);
    let parts = super::chunks::map_chunks(items, |chunk| at_or_above(chunk, &thresholds, values));
    let mut tops: [Vec<f64>; K] = core::array::from_fn(|_| Vec::new());
    for part in parts {
        for (top, values) in tops.iter_mut().zip(part) {
            top.extend(values);
        }
    }
    tops.map(|top| (top.len() >= needed).then_some(top))
}

/// Per component, the values of `items` at or above its threshold.
fn at_or_above<T, const K: usize>(
    items: &[T],
    thresholds: &[f64; K],
    values: &impl Fn(&T) -> [f64; K],
) -> [Vec<f64>; K] {
    let mut tops: [Vec<f64>; K] = core::array::from_fn(|_| Vec::new());
    for item in items {
        let v = values(item);
        for k in 0..K {
            if v[k].total_cmp(&thresholds[k]) != Ordering::Less {
                tops[k].push(v[k]);
            }
        }
    }
    tops
}

/// Per component, a value of the strided sample a few standard deviations below its
/// q-quantile.
fn sample_thresholds<T, const K: usize>(items: &[T], q: f64, values: &impl Fn(&T) -> [f64; K]) -> [f64; K] {
    let stride = items.len() / SAMPLE;
    let sample: Vec<[f64; K]> = items.iter().step_by(stride).map(values).collect();
    let m = sample.len() as f64;
    let below = q * m - MARGIN_SIGMAS * (m * q * (1.0 - q)).sqrt() - 1.0;
    let index = below.clamp(0.0, m - 1.0) as usize;
    core::array::from_fn(|k| {
        let mut column: Vec<f64> = sample.iter().map(|v| v[k]).collect();
        *column.select_nth_unstable_by(index, f64::total_cmp).1
    })
}

/// Order statistic `rank` of `values`, interpolated by `fraction` towards the next one;
/// reorders `values`.
fn interpolate(values: &mut [f64], rank: usize, fraction: f64) -> f64 {
    let (_, at_rank, above) = values.select_nth_unstable_by(rank, f64::total_cmp);
    let at_rank = *at_rank;
    if fraction == 0.0 {
        return at_rank;
    }
    let next = above.iter().copied().fold(f64::INFINITY, f64::min);
    at_rank + (next - at_rank) * fraction
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The definition: sort everything, interpolate between neighbours.
    fn sorted_quantile(values: &[f64], q: f64) -> f64 {
        let mut sorted = values.to_vec();
        sorted.sort_by(f64::total_cmp);
        let pos = q * (sorted.len() - 1) as f64;
        let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
        if lo == hi {
            return sorted[lo];
        }
        sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64)
    }

    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    fn check(values: &[f64], what: &str) {
        for q in [0.0, 0.05, 0.5, 0.95, 0.999, 1.0] {
            let [got] = quantiles_by(values, q, |v| [*v]);
            assert_eq!(
                got.to_bits(),
                sorted_quantile(values, q).to_bits(),
                "{what}, q = {q}"
            );
        }
    }

    #[test]
    fn random_sets_above_and_below_the_sampling_size() {
        let mut state = 3;
        for n in [1, 2, 17, SAMPLED_FROM - 1, SAMPLED_FROM, 10_000, 100_003] {
            let values: Vec<f64> = (0..n).map(|_| lcg(&mut state)).collect();
            check(&values, &format!("uniform, n = {n}"));
        }
    }

    #[test]
    fn orders_that_fool_a_strided_sample_still_give_the_exact_quantile() {
        let n = 50_000;
        let stride = n / SAMPLE;
        // Every sampled value is tiny and everything else is large: the threshold lands
        // far below the quantile (a large copy, still exact) ...
        let low_on_stride: Vec<f64> = (0..n)
            .map(|i| if i % stride == 0 { 0.0 } else { 1.0 + i as f64 })
            .collect();
        check(&low_on_stride, "small values on the sampling stride");
        // ... or far above it, which must fall back to the whole set.
        let high_on_stride: Vec<f64> = (0..n)
            .map(|i| if i % stride == 0 { 1e9 } else { i as f64 })
            .collect();
        check(&high_on_stride, "large values on the sampling stride");
    }

    #[test]
    fn components_are_independent() {
        let mut state = 5;
        let pairs: Vec<[f64; 2]> = (0..30_000).map(|_| [lcg(&mut state), -lcg(&mut state)]).collect();
        let [a, b] = quantiles_by(&pairs, 0.95, |p| *p);
        let column = |k: usize| pairs.iter().map(|p| p[k]).collect::<Vec<_>>();
        assert_eq!(a.to_bits(), sorted_quantile(&column(0), 0.95).to_bits());
        assert_eq!(b.to_bits(), sorted_quantile(&column(1), 0.95).to_bits());
    }

    #[test]
    fn ties_sorted_runs_and_non_finite_values() {
        let n = 20_000;
        check(&vec![2.5; n], "all equal");
        check(
            &(0..n).map(|i| (i / 1000) as f64).collect::<Vec<_>>(),
            "long ties",
        );
        check(&(0..n).rev().map(|i| i as f64).collect::<Vec<_>>(), "descending");
        let mut state = 11;
        let mut with_specials: Vec<f64> = (0..n).map(|_| lcg(&mut state)).collect();
        with_specials[5] = f64::INFINITY;
        with_specials[77] = f64::NAN;
        check(&with_specials, "an infinity and a NaN");
    }
}

//! Statistics of position errors, as reported by the paper (max, min, mean) and beyond
//! (rms, 95th percentile).

use pkcal_core::Pose;

mod chunks;
mod quantile;
mod summary;

pub use summary::{ComponentSummary, ErrorMoments, ErrorSummary};

/// Per component: the largest and smallest value, the sum and the sum of squares.
#[derive(Debug, Clone, Copy)]
struct Moments<const K: usize>([(f64, f64, f64, f64); K]);

impl<const K: usize> Default for Moments<K> {
    fn default() -> Self {
        Self([(f64::NEG_INFINITY, f64::INFINITY, 0.0, 0.0); K])
    }
}

impl<const K: usize> Moments<K> {
    /// Of `values` over `items`, summed in order.
    fn of<T>(items: &[T], values: &impl Fn(&T) -> [f64; K]) -> Self {
        let mut m = Self::default();
        for v in items.iter().map(values) {
            m.push(v);
        }
        m
    }

    /// Adds one value per component.
    #[inline]
    fn push(&mut self, v: [f64; K]) {
        for (a, v) in self.0.iter_mut().zip(v) {
            *a = (a.0.max(v), a.1.min(v), a.2 + v, a.3 + v * v);
        }
    }

    /// These moments followed by those of the next chunk.
    fn then(mut self, next: Self) -> Self {
        for (a, b) in self.0.iter_mut().zip(next.0) {
            *a = (a.0.max(b.0), a.1.min(b.1), a.2 + b.2, a.3 + b.3);
        }
        self
    }
}

/// Statistics of the absolute value of one error component over a set of poses.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ComponentStats {
    /// Largest absolute error.
    pub max: f64,
    /// Smallest absolute error.
    pub min: f64,
    /// Mean absolute error.
    pub mean: f64,
    /// Root mean square.
    pub rms: f64,
    /// 95th percentile of the absolute error (linear interpolation between order
    /// statistics).
    pub p95: f64,
}

impl ComponentStats {
    /// Statistics of |v| over `values`; all zero for an empty set.
    #[must_use]
    pub fn of(values: impl IntoIterator<Item = f64>) -> Self {
        let values: Vec<f64> = values.into_iter().collect();
        Self::of_slice(&values, |v| *v)
    }

    /// Statistics of |value(item)| over `items`, without collecting the values.
    pub fn of_slice<T: Sync>(items: &[T], value: impl Fn(&T) -> f64 + Sync) -> Self {
        let [stats] = Self::of_components(items, |item| [value(item)]);
        stats
    }

    /// Statistics of the absolute value of each of K components over `items`, in two
    /// passes over them: one for the extremes and sums, one for the percentiles. Sums run
    /// in order within fixed chunks of 16,384 items ([`ErrorMoments::CHUNK`]) and then over the chunks in
    /// order, so the bits do not depend on threads (up to a chunk: a plain sum).
    pub fn of_components<T: Sync, const K: usize>(
        items: &[T],
        values: impl Fn(&T) -> [f64; K] + Sync,
    ) -> [Self; K] {
        if items.is_empty() {
            return [Self::default(); K];
        }
        let abs = |item: &T| values(item).map(f64::abs);
        let parts = chunks::map_chunks(items, |chunk| Moments::of(chunk, &abs));
        let moments = parts.into_iter().reduce(Moments::then).unwrap_or_default();
        let p95 = quantile::quantiles_by(items, 0.95, abs);
        let n = items.len() as f64;
        core::array::from_fn(|k| {
            let (max, min, sum, sum_sq) = moments.0[k];
            Self {
                max,
                min,
                mean: sum / n,
                rms: (sum_sq / n).sqrt(),
                p95: p95[k],
            }
        })
    }

    /// The same statistics multiplied by `factor` (for a change of unit).
    #[must_use]
    pub fn scaled(&self, factor: f64) -> Self {
        let ComponentSummary { max, min, mean, rms } = self.summary().scaled(factor);
        let p95 = self.p95 * factor;
        Self {
            max,
            min,
            mean,
            rms,
            p95,
        }
    }

    /// The statistics without the percentile.
    #[must_use]
    pub fn summary(&self) -> ComponentSummary {
        ComponentSummary {
            max: self.max,
            min: self.min,
            mean: self.mean,
            rms: self.rms,
        }
    }
}

/// The components whose statistics [`ErrorStats`] reports: x, y and the Euclidean norm.
#[inline]
fn error_components(e: &Pose<2>) -> [f64; 3] {
    [e.x, e.y, e.norm()]
}

/// Statistics of planar position errors: each component and the Euclidean norm.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorStats {
    /// |error x|.
    pub x: ComponentStats,
    /// |error y|.
    pub y: ComponentStats,
    /// Euclidean error.
    pub norm: ComponentStats,
}

impl ErrorStats {
    /// Statistics of a set of error vectors.
    #[must_use]
    pub fn of(errors: &[Pose<2>]) -> Self {
        let [x, y, norm] = ComponentStats::of_components(errors, error_components);
        Self { x, y, norm }
    }

    /// The statistics without the percentile.
    #[must_use]
    pub fn summary(&self) -> ErrorSummary {
        ErrorSummary {
            x: self.x.summary(),
            y: self.y.summary(),
            norm: self.norm.summary(),
        }
    }

    /// The same statistics multiplied by `factor` (1000: mm to µm).
    #[must_use]
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            x: self.x.scaled(factor),
            y: self.y.scaled(factor),
            norm: self.norm.scaled(factor),
        }
    }
}

/// σ per axis from the median Euclidean residual (2-D Gaussian: median |r| = σ·sqrt(2 ln 2));
/// 0 for no residuals.
pub(crate) fn median_sigma(mut norms: Vec<f64>) -> f64 {
    if norms.is_empty() {
        return 0.0;
    }
    norms.sort_by(f64::total_cmp);
    norms[norms.len() / 2] / (2.0 * 2f64.ln()).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_of_a_known_set() {
        let s = ComponentStats::of([3.0, -4.0, 0.0, 1.0, -2.0]);
        assert_eq!(s.max, 4.0);
        assert_eq!(s.min, 0.0);
        assert!((s.mean - 2.0).abs() < 1e-15);
        assert!((s.rms - 6f64.sqrt()).abs() < 1e-15);
        // Sorted |v|: 0 1 2 3 4; position 0.95·4 = 3.8 → 3.8.
        assert!((s.p95 - 3.8).abs() < 1e-12);
        assert_eq!(ComponentStats::of(std::iter::empty()), ComponentStats::default());
    }

    #[test]
    fn percentiles_by_selection_equal_those_of_the_sorted_values() {
        let mut state = 7u64;
        for n in [1usize, 2, 3, 20, 21, 999, 1000] {
            let values: Vec<f64> = (0..n)
                .map(|_| {
                    state = state
                        .wrapping_mul(6_364_136_223_846_793_005)
                        .wrapping_add(1_442_695_040_888_963_407);
                    (state >> 11) as f64 / (1u64 << 53) as f64
                })
                .collect();
            let mut sorted = values.clone();
            sorted.sort_by(f64::total_cmp);
            let pos = 0.95 * (n - 1) as f64;
            let (lo, hi) = (pos.floor() as usize, pos.ceil() as usize);
            let expected = sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo as f64);
            assert_eq!(ComponentStats::of(values).p95, expected, "n = {n}");
        }
    }

    #[test]
    fn a_series_of_many_chunks_has_the_statistics_of_the_whole() {
        let n = 3 * chunks::CHUNK + 5;
        let errors: Vec<Pose<2>> = (0..n)
            .map(|i| {
                let t = i as f64 * 0.001;
                Pose::<2>::new(t.sin() * 1e-2, (3.0 * t).cos() * 2e-2 - 1e-3)
            })
            .collect();
        let s = ErrorStats::of(&errors);
        let xs: Vec<f64> = errors.iter().map(|e| e.x.abs()).collect();
        let mut sorted = xs.clone();
        sorted.sort_by(f64::total_cmp);
        assert_eq!(s.x.max, sorted[n - 1]);
        assert_eq!(s.x.min, sorted[0]);
        let mean = xs.iter().sum::<f64>() / n as f64;
        let rms = (xs.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
        assert!(
            (s.x.mean - mean).abs() <= 1e-12 * mean,
            "{} against {mean}",
            s.x.mean
        );
        assert!((s.x.rms - rms).abs() <= 1e-12 * rms);
        let pos = 0.95 * (n - 1) as f64;
        let lo = pos.floor() as usize;
        let p95 = sorted[lo] + (sorted[lo + 1] - sorted[lo]) * (pos - lo as f64);
        assert_eq!(s.x.p95, p95);
        let norms: Vec<f64> = errors.iter().map(Pose::norm).collect();
        assert_eq!(s.norm, ComponentStats::of(norms));
    }

    #[test]
    fn norm_stats_use_the_euclidean_length() {
        let s = ErrorStats::of(&[Pose::<2>::new(3.0, 4.0), Pose::<2>::new(0.0, -1.0)]);
        assert_eq!(s.norm.max, 5.0);
        assert_eq!(s.y.max, 4.0);
        assert_eq!(s.scaled(1000.0).norm.min, 1000.0);
    }
}

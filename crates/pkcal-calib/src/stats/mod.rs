//! Statistics of position errors, as reported by the paper (max, min, mean) and beyond
//! (rms, 95th percentile).

use pkcal_core::Pose;

mod quantile;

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
    pub fn of_slice<T>(items: &[T], value: impl Fn(&T) -> f64) -> Self {
        let [stats] = Self::of_components(items, |item| [value(item)]);
        stats
    }

    /// Statistics of the absolute value of each of K components over `items`, in two
    /// passes over them: one for the extremes and sums (each summed in order, so the bits
    /// equal a plain sum), one for the percentiles.
    pub fn of_components<T, const K: usize>(items: &[T], values: impl Fn(&T) -> [f64; K]) -> [Self; K] {
        if items.is_empty() {
            return [Self::default(); K];
        }
        let abs = |item: &T| values(item).map(f64::abs);
        let mut acc = [(f64::NEG_INFINITY, f64::INFINITY, 0.0, 0.0); K];
        for v in items.iter().map(abs) {
            for (a, v) in acc.iter_mut().zip(v) {
                *a = (a.0.max(v), a.1.min(v), a.2 + v, a.3 + v * v);
            }
        }
        let p95 = quantile::quantiles_by(items, 0.95, abs);
        let n = items.len() as f64;
        core::array::from_fn(|k| {
            let (max, min, sum, sum_sq) = acc[k];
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
        Self {
            max: self.max * factor,
            min: self.min * factor,
            mean: self.mean * factor,
            rms: self.rms * factor,
            p95: self.p95 * factor,
        }
    }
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
        let [x, y, norm] = ComponentStats::of_components(errors, |e| [e.x, e.y, e.norm()]);
        Self { x, y, norm }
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
    fn norm_stats_use_the_euclidean_length() {
        let s = ErrorStats::of(&[Pose::<2>::new(3.0, 4.0), Pose::<2>::new(0.0, -1.0)]);
        assert_eq!(s.norm.max, 5.0);
        assert_eq!(s.y.max, 4.0);
        assert_eq!(s.scaled(1000.0).norm.min, 1000.0);
    }
}

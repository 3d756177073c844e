//! The statistics a single streaming pass gives (extremes, mean, rms; no percentile), for
//! runs too long to keep: the same bits as [`ErrorStats`](super::ErrorStats) where both
//! exist.

use pkcal_core::Pose;

use super::{Moments, error_components};

/// Max, min, mean and rms of the absolute value of one error component.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ComponentSummary {
    /// Largest absolute error.
    pub max: f64,
    /// Smallest absolute error.
    pub min: f64,
    /// Mean absolute error.
    pub mean: f64,
    /// Root mean square.
    pub rms: f64,
}

impl ComponentSummary {
    /// The same summary multiplied by `factor` (for a change of unit).
    #[must_use]
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            max: self.max * factor,
            min: self.min * factor,
            mean: self.mean * factor,
            rms: self.rms * factor,
        }
    }
}

/// [`ComponentSummary`] of planar position errors: each component and the Euclidean norm.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ErrorSummary {
    /// |error x|.
    pub x: ComponentSummary,
    /// |error y|.
    pub y: ComponentSummary,
    /// Euclidean error.
    pub norm: ComponentSummary,
}

impl ErrorSummary {
    /// The same summary multiplied by `factor` (1000: mm to µm).
    #[must_use]
    pub fn scaled(&self, factor: f64) -> Self {
        Self {
            x: self.x.scaled(factor),
            y: self.y.scaled(factor),
            norm: self.norm.scaled(factor),
        }
    }
}

/// The moments of error vectors added one at a time.
///
/// [`ErrorStats::of`](super::ErrorStats::of) sums in order within consecutive chunks of
/// [`ErrorMoments::CHUNK`] errors and then over the chunks in order. Accumulating each such
/// chunk in its own `ErrorMoments` and joining them in order with [`ErrorMoments::then`]
/// gives its max, min, mean and rms bit for bit.
#[derive(Debug, Clone, Copy, Default)]
pub struct ErrorMoments {
    moments: Moments<3>,
    count: usize,
}

impl ErrorMoments {
    /// Errors per chunk of [`ErrorStats::of`](super::ErrorStats::of)'s sums.
    pub const CHUNK: usize = super::chunks::CHUNK;

    /// Adds one error vector.
    #[inline]
    pub fn push(&mut self, error: &Pose<2>) {
        self.moments.push(error_components(error).map(f64::abs));
        self.count += 1;
    }

    /// These moments followed by those of the next chunk.
    #[must_use]
    pub fn then(self, next: Self) -> Self {
        Self {
            moments: self.moments.then(next.moments),
            count: self.count + next.count,
        }
    }

    /// Errors added so far.
    #[must_use]
    pub fn count(&self) -> usize {
        self.count
    }

    /// The summary of the errors added (all zero for none, as [`ErrorStats::of`](super::ErrorStats::of)).
    #[must_use]
    pub fn summary(&self) -> ErrorSummary {
        if self.count == 0 {
            return ErrorSummary::default();
        }
        let n = self.count as f64;
        let [x, y, norm] = self.moments.0.map(|(max, min, sum, sum_sq)| ComponentSummary {
            max,
            min,
            mean: sum / n,
            rms: (sum_sq / n).sqrt(),
        });
        ErrorSummary { x, y, norm }
    }
}

#[cfg(test)]
mod tests {
    use super::super::ErrorStats;
    use super::*;

    fn errors(n: usize, seed: u64) -> Vec<Pose<2>> {
        let mut state = seed;
        let mut draw = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        (0..n).map(|_| Pose::<2>::new(draw(), 1e-3 * draw())).collect()
    }

    fn streamed(errors: &[Pose<2>]) -> ErrorSummary {
        let total = errors
            .chunks(ErrorMoments::CHUNK)
            .map(|chunk| {
                let mut m = ErrorMoments::default();
                chunk.iter().for_each(|e| m.push(e));
                m
            })
            .reduce(ErrorMoments::then)
            .unwrap_or_default();
        assert_eq!(total.count(), errors.len());
        total.summary()
    }

    #[test]
    fn chunked_moments_equal_the_two_pass_statistics_bit_for_bit() {
        let c = ErrorMoments::CHUNK;
        for n in [0, 1, 2, 1000, c - 1, c, c + 1, 3 * c + 17, 70_001] {
            let e = errors(n, n as u64 + 5);
            let two_pass = ErrorStats::of(&e).summary();
            assert_eq!(streamed(&e), two_pass, "n = {n}");
            // Bits, not only values (PartialEq would let −0 equal 0).
            for (a, b) in [
                (streamed(&e).norm.rms, two_pass.norm.rms),
                (streamed(&e).y.min, two_pass.y.min),
            ] {
                assert_eq!(a.to_bits(), b.to_bits(), "n = {n}");
            }
        }
    }
}

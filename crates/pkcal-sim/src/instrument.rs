//! A virtual measuring instrument (laser tracker, CMM): the true pose plus Gaussian noise
//! of σ per axis, averaged over R repeated readings, reproducible from a seed.

use pkcal_core::Pose;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// What an instrument is: its noise and how many readings are averaged per measurement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Instrument {
    /// Standard deviation of one reading per axis, µm (0: a perfect instrument).
    pub noise_um: f64,
    /// Readings averaged per measured pose (≥ 1).
    pub repeats: u32,
}

impl Default for Instrument {
    fn default() -> Self {
        Self {
            noise_um: 0.0,
            repeats: 1,
        }
    }
}

/// An [`Instrument`] with its random stream. The stream is ChaCha8 seeded from a `u64`:
/// the same seed gives the same readings on every platform.
#[derive(Debug, Clone)]
pub struct VirtualInstrument {
    instrument: Instrument,
    rng: ChaCha8Rng,
    normal: Option<Normal<f64>>,
}

impl VirtualInstrument {
    /// An instrument with its random stream seeded by `seed`. A non-finite or negative
    /// noise, or zero repeats, is the caller's to refuse; here they act as no noise and
    /// one reading.
    #[must_use]
    pub fn new(instrument: Instrument, seed: u64) -> Self {
        let sigma_mm = instrument.noise_um * 1e-3;
        let normal = (sigma_mm.is_finite() && sigma_mm > 0.0)
            .then(|| Normal::new(0.0, sigma_mm).ok())
            .flatten();
        Self {
            instrument,
            rng: ChaCha8Rng::seed_from_u64(seed),
            normal,
        }
    }

    /// The instrument's description.
    #[must_use]
    pub fn instrument(&self) -> Instrument {
        self.instrument
    }

    /// The reading of a true pose: the mean of R noisy readings.
    pub fn measure<const M: usize>(&mut self, truth: &Pose<M>) -> Pose<M> {
        let Some(normal) = self.normal else {
            return *truth;
        };
        let r = self.instrument.repeats.max(1);
        let mut sum = Pose::<M>::zeros();
        for _ in 0..r {
            for k in 0..M {
                sum[k] += normal.sample(&mut self.rng);
            }
        }
        truth + sum / f64::from(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spread(instrument: Instrument, seed: u64, n: usize) -> f64 {
        let mut vi = VirtualInstrument::new(instrument, seed);
        let truth = Pose::<2>::new(100.0, 200.0);
        let sum_sq: f64 = (0..n).map(|_| (vi.measure(&truth) - truth).norm_squared()).sum();
        (sum_sq / (2 * n) as f64).sqrt() * 1e3
    }

    #[test]
    fn noise_has_the_given_sigma_and_averaging_lowers_it_by_root_r() {
        let s1 = spread(
            Instrument {
                noise_um: 5.0,
                repeats: 1,
            },
            7,
            20_000,
        );
        let s4 = spread(
            Instrument {
                noise_um: 5.0,
                repeats: 4,
            },
            7,
            20_000,
        );
        assert!((s1 - 5.0).abs() < 0.1, "{s1}");
        assert!((s4 - 2.5).abs() < 0.05, "{s4}");
    }

    #[test]
    fn same_seed_same_readings() {
        let inst = Instrument {
            noise_um: 3.0,
            repeats: 2,
        };
        let mut a = VirtualInstrument::new(inst, 42);
        let mut b = VirtualInstrument::new(inst, 42);
        let mut c = VirtualInstrument::new(inst, 43);
        let p = Pose::<2>::new(1.0, 2.0);
        let (ra, rb, rc) = (a.measure(&p), b.measure(&p), c.measure(&p));
        assert_eq!(ra, rb);
        assert_ne!(ra, rc);
    }

    #[test]
    fn a_perfect_instrument_reads_the_truth() {
        let mut vi = VirtualInstrument::new(Instrument::default(), 1);
        let p = Pose::<2>::new(1.5, -2.0);
        assert_eq!(vi.measure(&p), p);
    }
}

//! The statistics of the robust residual test: the MAD scale, Huber's weights and the
//! χ² critical values the studentized statistics are compared with.

/// 1/Φ⁻¹(3/4): the MAD of Gaussian values times this is their σ.
pub const MAD_TO_SIGMA: f64 = 1.482_602_218_505_602;

/// Huber's tuning constant, in robust σ: 95 % efficiency under Gaussian noise (the
/// scissor's identification uses the same).
pub const HUBER_K: f64 = 1.345;

/// The robust scale of `values`: 1.4826 × the median absolute deviation from their median
/// (σ for Gaussian values; one gross value cannot move it). 0 for an empty set.
#[must_use]
pub fn mad_scale(values: &[f64]) -> f64 {
    let Some(centre) = median(values.to_vec()) else {
        return 0.0;
    };
    let deviations: Vec<f64> = values.iter().map(|v| (v - centre).abs()).collect();
    median(deviations).map_or(0.0, |m| MAD_TO_SIGMA * m)
}

/// The median (the mean of the middle two for an even count); `None` when empty.
fn median(mut v: Vec<f64>) -> Option<f64> {
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// Huber's IRLS weight ψ(u)/u = min(1, k/|u|) of a residual of `u` robust σ (weight 1 at
/// u = 0).
#[must_use]
pub fn huber_weight(u: f64, k: f64) -> f64 {
    if u.abs() <= k { 1.0 } else { k / u.abs() }
}

/// erfc(x) for x ≥ 0, relative error below 1.2e-7 everywhere (Numerical Recipes' `erfcc`,
/// a Chebyshev fit of exp(x²)·erfc(x)).
fn erfc(x: f64) -> f64 {
    let z = x.abs();
    let t = 1.0 / (1.0 + 0.5 * z);
    let poly = -z * z - 1.265_512_23
        + t * (1.000_023_68
            + t * (0.374_091_96
                + t * (0.096_784_18
                    + t * (-0.186_288_06
                        + t * (0.278_868_07
                            + t * (-1.135_203_98
                                + t * (1.488_515_87 + t * (-0.822_152_23 + t * 0.170_872_77))))))));
    let r = t * poly.exp();
    if x >= 0.0 { r } else { 2.0 - r }
}

/// P(χ²_k > x), for `k` ≥ 1 degrees of freedom, in closed form (the series in x/2 of the
/// incomplete gamma function of integer or half-integer order; Abramowitz & Stegun 26.4.4
/// and 26.4.5).
#[must_use]
pub fn chi2_survival(x: f64, k: usize) -> f64 {
    if x <= 0.0 {
        return 1.0;
    }
    let h = 0.5 * x;
    let e = (-h).exp();
    if k % 2 == 0 {
        // e^{-h} Σ_{j < k/2} h^j / j!
        let mut term = 1.0;
        let mut sum = 1.0;
        for j in 1..k / 2 {
            term *= h / j as f64;
            sum += term;
        }
        e * sum
    } else {
        // erfc(√h) + e^{-h} Σ_{j ≤ (k−3)/2} h^{j+1/2} / Γ(j + 3/2)
        let mut sum = 0.0;
        let mut term = h.sqrt() / (0.5 * std::f64::consts::PI.sqrt());
        for j in 0..(k - 1) / 2 {
            sum += term;
            term *= h / (j as f64 + 1.5);
        }
        erfc(h.sqrt()) + e * sum
    }
}

/// The x with P(χ²_k > x) = `p` (0 < p < 1), by bisection of [`chi2_survival`] to a
/// relative 1e-12.
#[must_use]
pub fn chi2_critical(k: usize, p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    while chi2_survival(hi, k.max(1)) > p && hi < 1e6 {
        hi *= 2.0;
    }
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if chi2_survival(mid, k.max(1)) > p {
            lo = mid;
        } else {
            hi = mid;
        }
        if hi - lo <= 1e-12 * hi {
            break;
        }
    }
    0.5 * (lo + hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mad_scale_of_a_known_set() {
        // Median 3, absolute deviations 2, 1, 0, 1, 97 → median 1; the 100 does not count.
        assert!((mad_scale(&[1.0, 2.0, 3.0, 4.0, 100.0]) - MAD_TO_SIGMA).abs() < 1e-15);
        // Even count: median 2.5, deviations 1.5, 0.5, 0.5, 1.5 → 1.0.
        assert!((mad_scale(&[1.0, 2.0, 3.0, 4.0]) - MAD_TO_SIGMA).abs() < 1e-15);
        assert_eq!(mad_scale(&[]), 0.0);
    }

    #[test]
    fn the_mad_constant_is_the_inverse_of_the_normal_quartile() {
        // Φ(0.6744897501960817) = 3/4, i.e. erfc(q/√2) = 1/2.
        let q = 1.0 / MAD_TO_SIGMA;
        assert!((q - 0.674_489_750_196_081_7).abs() < 1e-12);
        assert!((erfc(q / 2f64.sqrt()) - 0.5).abs() < 1e-7);
    }

    #[test]
    fn huber_weights_follow_the_formula() {
        for u in [-10.0, -1.345, -0.3, 0.0, 0.5, 1.345, 2.0, 50.0] {
            // ψ(u) = u for |u| ≤ k, k·sign(u) beyond; the weight is ψ(u)/u.
            let psi: f64 = if f64::abs(u) <= HUBER_K {
                u
            } else {
                HUBER_K * f64::signum(u)
            };
            let expected = if u == 0.0 { 1.0 } else { psi / u };
            assert!((huber_weight(u, HUBER_K) - expected).abs() < 1e-15, "{u}");
        }
    }

    #[test]
    fn chi2_critical_values_match_the_tables() {
        // Tables (Abramowitz & Stegun 26.8): χ²₁ 5 % 3.841459, χ²₃ 1 % 11.344867,
        // χ²₆ 0.1 % 22.457744; χ²₂ in closed form −2 ln p.
        assert!((chi2_critical(1, 0.05) - 3.841_459).abs() < 1e-5);
        assert!((chi2_critical(3, 0.01) - 11.344_867).abs() < 1e-5);
        assert!((chi2_critical(6, 0.001) - 22.457_744).abs() < 1e-5);
        for p in [0.5, 1e-3, 1e-9] {
            assert!((chi2_critical(2, p) + 2.0 * f64::ln(p)).abs() < 1e-9 * (1.0 - f64::ln(p)));
        }
        // χ²₁ = Z²: the tail at 5.0² is erfc(5/√2) = 5.733e-7.
        assert!((chi2_survival(25.0, 1) / 5.733_031_438_470_7e-7 - 1.0).abs() < 2e-7);
    }
}

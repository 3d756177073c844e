//! The F distribution's upper tail for whole degrees of freedom, in closed form: the
//! regularized incomplete beta function I_x(a, b) is a finite sum when a or b is a whole
//! number (Abramowitz & Stegun 26.5.6 and 26.6.4), and P(F(d₁, d₂) > f) = I_x(d₂/2, d₁/2)
//! with x = d₂ / (d₂ + d₁ f).

/// I_x(a, b) for a whole number `b` ≥ 1: Σ_{j<b} Γ(a+j) / (Γ(a) j!) · x^a (1 − x)^j.
fn beta_whole_b(x: f64, a: f64, b: usize) -> f64 {
    let (lead, rest) = (x.powf(a), 1.0 - x);
    let mut term = 1.0;
    let mut sum = 1.0;
    for j in 1..b {
        term *= (a + j as f64 - 1.0) / j as f64 * rest;
        sum += term;
    }
    (lead * sum).clamp(0.0, 1.0)
}

/// The degrees of freedom used for F(d₁, d₂): as given when either is even or both are 1;
/// when both are odd, d₂ − 1 (a slightly heavier tail, so the test is conservative by a
/// hair), or d₁ + 1 for d₂ = 1 (the tests here never have fewer than 6).
fn usable(d1: usize, d2: usize) -> (usize, usize) {
    match (d1 % 2, d2 % 2, d2) {
        (0, _, _) | (_, 0, _) => (d1, d2),
        (_, _, 1) if d1 == 1 => (1, 1),
        (_, _, 1) => (d1 + 1, 1),
        _ => (d1, d2 - 1),
    }
}

/// P(F(d₁, d₂) > f) for whole d₁, d₂ ≥ 1 (both odd: d₂ − 1, see [`usable`]).
#[must_use]
pub(crate) fn f_survival(d1: usize, d2: usize, f: f64) -> f64 {
    if f <= 0.0 || d1 == 0 || d2 == 0 {
        return 1.0;
    }
    let (d1, d2) = usable(d1, d2);
    let x = d2 as f64 / (d2 as f64 + d1 as f64 * f);
    if d1 % 2 == 0 {
        beta_whole_b(x, d2 as f64 / 2.0, d1 / 2)
    } else if d2 % 2 == 0 {
        // I_x(a, b) = 1 − I_{1−x}(b, a), a = d₂/2 whole.
        (1.0 - beta_whole_b(1.0 - x, d1 as f64 / 2.0, d2 / 2)).clamp(0.0, 1.0)
    } else {
        // F(1, 1): the square of a Cauchy variate.
        let t = f.sqrt();
        1.0 - 2.0 / core::f64::consts::PI * t.atan()
    }
}

/// The upper-tail point f with P(F(d₁, d₂) > f) = p (0 < p < 1), by bisection of
/// [`f_survival`] to a relative 1e-12.
#[must_use]
pub(crate) fn f_critical(d1: usize, d2: usize, p: f64) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    while f_survival(d1, d2, hi) > p && hi < 1e300 {
        lo = hi;
        hi *= 2.0;
    }
    while hi - lo > 1e-12 * hi {
        let mid = 0.5 * (lo + hi);
        if f_survival(d1, d2, mid) > p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The F density, for the integral below.
    fn density(d1: f64, d2: f64, x: f64) -> f64 {
        let ln_beta = ln_gamma(d1 / 2.0) + ln_gamma(d2 / 2.0) - ln_gamma((d1 + d2) / 2.0);
        let ln = 0.5 * d1 * (d1 / d2).ln() + (0.5 * d1 - 1.0) * x.ln()
            - 0.5 * (d1 + d2) * (1.0 + d1 * x / d2).ln()
            - ln_beta;
        ln.exp()
    }

    /// ln Γ(x) for x ≥ 0.5 (Lanczos, g = 7, nine terms).
    fn ln_gamma(x: f64) -> f64 {
        const C: [f64; 9] = [
            0.999_999_999_999_809_9,
            676.520_368_121_885_1,
            -1_259.139_216_722_402_8,
            771.323_428_777_653_1,
            -176.615_029_162_140_6,
            12.507_343_278_686_905,
            -0.138_571_095_265_720_12,
            9.984_369_578_019_572e-6,
            1.505_632_735_149_311_6e-7,
        ];
        let x = x - 1.0;
        let t = x + 7.5;
        let s = C[1..]
            .iter()
            .enumerate()
            .fold(C[0], |s, (i, c)| s + c / (x + i as f64 + 1.0));
        0.5 * (2.0 * core::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + s.ln()
    }

    /// P(F > f) by Simpson's rule on the density in the variable u = 1/(1 + x) (finite range).
    fn survival_by_quadrature(d1: usize, d2: usize, f: f64) -> f64 {
        let (d1, d2) = (d1 as f64, d2 as f64);
        let u_hi = 1.0 / (1.0 + f);
        let n = 20_000;
        let h = u_hi / n as f64;
        let g = |u: f64| {
            if u <= 0.0 {
                return 0.0;
            }
            let x = 1.0 / u - 1.0;
            density(d1, d2, x) / (u * u)
        };
        let mut s = g(0.0) + g(u_hi);
        for i in 1..n {
            s += g(i as f64 * h) * if i % 2 == 1 { 4.0 } else { 2.0 };
        }
        s * h / 3.0
    }

    #[test]
    fn survival_matches_the_integral_of_the_density() {
        for (d1, d2) in [(2, 10), (3, 20), (3, 40), (4, 7), (6, 30), (1, 12)] {
            for f in [0.5, 2.0, 6.0] {
                let (closed, quad) = (f_survival(d1, d2, f), survival_by_quadrature(d1, d2, f));
                assert!(
                    (closed - quad).abs() < 1e-6 * quad.max(1e-3),
                    "F({d1}, {d2}) at {f}: closed form {closed}, quadrature {quad}"
                );
            }
        }
    }

    #[test]
    fn two_numerator_degrees_match_the_scissors_closed_form() {
        for d in [6usize, 13, 40] {
            let p: f64 = 1e-8;
            let scissor = d as f64 / 2.0 * (p.powf(-2.0 / d as f64) - 1.0);
            let here = f_critical(2, d, p);
            assert!(
                (here - scissor).abs() < 1e-9 * scissor,
                "d {d}: {here} against {scissor}"
            );
        }
    }

    #[test]
    fn the_critical_value_has_the_level_as_its_tail() {
        for (d1, d2, p) in [(3, 60, 1e-8), (3, 42, 1e-3), (6, 96, 1e-9), (3, 33, 1e-6)] {
            let f = f_critical(d1, d2, p);
            let tail = f_survival(d1, d2, f);
            assert!(
                (tail - p).abs() < 1e-6 * p,
                "F({d1}, {d2}): tail {tail} at {f}, level {p}"
            );
        }
    }
}

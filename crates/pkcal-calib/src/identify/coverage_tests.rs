//! Honest uncertainty: the 95 % intervals of the reported parameters cover the truth as
//! often as they claim, at σ = 5 µm on an 11×11 grid (issue 11), and a parameter the data
//! do not determine has no standard error.

use super::*;
use pkcal_core::Scissor;

/// A reproducible Gaussian stream: splitmix64 and Box–Muller.
struct Gauss(u64);

impl Gauss {
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self, sigma: f64) -> f64 {
        let u = 1.0 - self.uniform();
        sigma * (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * self.uniform()).cos()
    }
}

/// The paper's real machine measured on an n×n grid, noise σ per axis (mm).
fn noisy_grid(real: &Scissor, n: usize, sigma: f64, seed: u64) -> Vec<Sample> {
    let mut g = Gauss(seed);
    let mut out = Vec::new();
    for j in 0..n {
        for i in 0..n {
            let p = Pose::<2>::new(
                150.0 + 400.0 * i as f64 / (n - 1) as f64,
                200.0 + 200.0 * j as f64 / (n - 1) as f64,
            );
            let command = real.ideal_inverse(&p).expect("inside");
            let truth = real.forward(&command).expect("fk");
            let measured = truth + Pose::<2>::new(g.normal(sigma), g.normal(sigma));
            out.push(Sample { command, measured });
        }
    }
    out
}

/// P(X ≤ k) for X ~ Binomial(n, p), summed exactly.
fn binomial_cdf(k: usize, n: usize, p: f64) -> f64 {
    let mut term = (1.0 - p).powi(n as i32); // P(X = 0)
    let mut sum = term;
    for x in 1..=k {
        term *= (n - x + 1) as f64 / x as f64 * p / (1.0 - p);
        sum += term;
    }
    sum
}

/// Per parameter: (covered, reported with a standard error, Σ z²) over `seeds` seeds.
fn coverage(seeds: u64, loss: Loss) -> Vec<(String, usize, usize, f64)> {
    let real = Scissor::paper_2015();
    let truth = real.params();
    let all_names = real.param_names();
    let mut tally: Vec<(String, usize, usize, f64)> =
        all_names.iter().map(|n| ((*n).to_owned(), 0, 0, 0.0)).collect();
    for seed in 0..seeds {
        let samples = noisy_grid(&real, 11, 5e-3, seed);
        let options = IdentifyOptions {
            free: (0..13).collect(),
            loss,
            ..Default::default()
        };
        let id = identify(&real.to_nominal(), &samples, &options).expect("identifies");
        for (name, (value, se)) in id.names.iter().zip(id.values.iter().zip(&id.std_errors)) {
            let k = all_names.iter().position(|n| n == name).expect("a parameter");
            let Some(se) = se else {
                assert!(
                    id.undetermined.iter().any(|d| d.iter().any(|(n, _)| n == name)),
                    "{name} not determined but in no named combination: {:?} {:?} {:?}",
                    id.undetermined,
                    id.names,
                    id.analysis.singular_values
                );
                continue;
            };
            let z = (value - truth[k]) / se;
            tally[k].1 += usize::from(z.abs() <= 1.959_964);
            tally[k].2 += 1;
            tally[k].3 += z * z;
        }
    }
    tally
}

/// The acceptance, derived from the binomial distribution: a parameter whose intervals
/// truly cover 90 % (the lower limit) shows `covered` ≤ L − 1 with probability
/// binomial_cdf(L − 1, N, 0.90); L is the smallest count with that probability above
/// 1e-4 (13 parameters: a false failure less than once in 700 runs). Both directions of a
/// wrong standard error: Σ z² over N seeds is χ²(N) when the errors are right; outside its
/// 99.99 % band (Wilson–Hilferty, z = ±3.89) the standard errors are too small or too large.
/// Both over the seeds where the parameter was reported with a standard error.
fn assert_honest(tally: &[(String, usize, usize, f64)], seeds: usize) {
    let mut reported = 0;
    for (name, covered, count, sum_z2) in tally {
        if *count == 0 {
            continue;
        }
        reported += 1;
        // Over the seeds where it was reported with a standard error (near the rank
        // tolerance a parameter may be determined in some seeds and not in others).
        let n = *count;
        let lowest = (0..=n).find(|l| binomial_cdf(*l, n, 0.90) > 1e-4).expect("some");
        let share = *covered as f64 / n as f64;
        eprintln!(
            "{name}: determined in {n}/{seeds} seeds, interval covers the truth in {covered}/{n} ({:.1} %), rms z {:.3}",
            100.0 * share,
            (sum_z2 / n as f64).sqrt()
        );
        assert!(
            *covered >= lowest,
            "{name}: covered {covered}/{n}, at least {lowest} needed"
        );
        if n >= 20 {
            let wh = |z: f64| {
                let n = n as f64;
                n * (1.0 - 2.0 / (9.0 * n) + z * (2.0 / (9.0 * n)).sqrt()).powi(3)
            };
            assert!(
                *sum_z2 > wh(-3.89) && *sum_z2 < wh(3.89),
                "{name}: Σz² = {sum_z2} over {n}"
            );
        }
    }
    assert!(reported >= 6, "only {reported} parameters reported with an error");
}

#[test]
fn intervals_cover_the_truth_as_often_as_they_claim() {
    assert_honest(&coverage(40, Loss::L2), 40);
}

/// The must-hold, full size: `cargo test --release -p pkcal-calib --lib
/// coverage_tests -- --ignored --nocapture`; the share must lie within 90–99 %.
#[test]
#[ignore = "200 seeds: run in release"]
fn intervals_cover_the_truth_in_200_seeds() {
    let tally = coverage(200, Loss::L2);
    assert_honest(&tally, 200);
    for (name, covered, count, _) in &tally {
        if *count > 0 {
            let share = *covered as f64 / *count as f64;
            assert!((0.90..=0.99).contains(&share), "{name}: {share}");
        }
    }
}

#[test]
fn binomial_cdf_matches_closed_forms() {
    assert!((binomial_cdf(40, 40, 0.9) - 1.0).abs() < 1e-12);
    assert!((binomial_cdf(0, 40, 0.9) - 0.1f64.powi(40)).abs() < 1e-50);
    // P(X ≤ 1) for n = 3, p = 0.5: 4/8.
    assert!((binomial_cdf(1, 3, 0.5) - 0.5).abs() < 1e-15);
}

#[test]
fn a_parameter_the_data_do_not_determine_has_no_standard_error() {
    // A Jacobian with two equal columns: a and b are seen only through a + b; c alone.
    let j = DMatrix::from_fn(6, 3, |r, c| match c {
        0 | 1 => (r + 1) as f64,
        _ => ((r * r) % 5) as f64,
    });
    let names: Vec<String> = ["a", "b", "c"].iter().map(|s| (*s).to_owned()).collect();
    let u = covariance::uncertainty(&j, 1.0, &names, |d| {
        // The exact rise of this linear model: |J d|².
        Some((&j * DVector::from_column_slice(d)).norm_squared())
    });
    assert_eq!(u.std_errors[0], None);
    assert_eq!(u.std_errors[1], None);
    // c: the pseudo-inverse restricted to the determined directions is (JᵀJ)⁻¹ of the
    // reduced problem with columns a + b and c.
    let reduced = DMatrix::from_fn(6, 2, |r, c| if c == 0 { j[(r, 0)] } else { j[(r, 2)] });
    let cov = (reduced.transpose() * &reduced).try_inverse().expect("regular");
    let se_c = u.std_errors[2].expect("determined");
    assert!(
        (se_c - cov[(1, 1)].sqrt()).abs() < 1e-9 * se_c,
        "{se_c} vs {}",
        cov[(1, 1)].sqrt()
    );
    assert_eq!(u.undetermined.len(), 1);
    let d = &u.undetermined[0];
    assert_eq!(d.len(), 2, "{d:?}");
    assert!((d[0].1 + d[1].1).abs() < 1e-9, "a − b: {d:?}");
}

#[test]
fn huber_survives_a_reading_off_by_a_hundred_metres() {
    let real = Scissor::paper_2015();
    let mut samples = noisy_grid(&real, 11, 5e-3, 3);
    samples[40].measured.x += 1e5;
    let options = IdentifyOptions {
        free: (0..13).collect(),
        loss: Loss::Huber,
        ..Default::default()
    };
    let id = identify(&real.to_nominal(), &samples, &options).expect("identifies");
    assert_eq!(id.outliers, vec![40]);
    // The fit is the fit of the good readings: σ = 5 µm per axis.
    let good: Vec<f64> = samples
        .iter()
        .enumerate()
        .filter(|(i, _)| *i != 40)
        .map(|(_, s)| (id.machine.forward(&s.command).expect("fk") - s.measured).norm())
        .collect();
    let rms = (good.iter().map(|r| r * r).sum::<f64>() / good.len() as f64).sqrt();
    assert!(rms < 10e-3, "rms of the good readings {rms} mm");
    for se in id.std_errors.iter().flatten() {
        assert!(se.is_finite() && *se < 1.0, "{se}");
    }
}

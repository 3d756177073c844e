//! The scattered map: a regularised thin-plate spline on any layout of measured poses,
//! with λ chosen by GCV in the eigenbasis of the projected kernel; the convex hull that
//! bounds the field, the check that the poses span an area, and the search for gaps.

use super::report::noise_estimate;
use super::{FitReport, FittedField, Gap, MapError, Method, Smoothing, rms_um};
use pkcal_core::compensation::thin_plate_kernel;
use pkcal_core::nalgebra::{DMatrix, DVector, Matrix2};
use pkcal_core::{ErrorField, Pose, ThinPlateField};

/// λ minimising a GCV score over a log-spaced range.
fn choose_lambda(score: impl Fn(f64) -> f64, lo_exp: f64, hi_exp: f64) -> f64 {
    let mut best = (f64::INFINITY, 0.0);
    let steps = ((hi_exp - lo_exp) * 10.0).round() as i32;
    for k in 0..=steps {
        let lambda = 10f64.powf(lo_exp + f64::from(k) / 10.0);
        let s = score(lambda);
        if s < best.0 {
            best = (s, lambda);
        }
    }
    best.1
}

/// Scaling of model poses for the thin-plate spline: centre and a length of ~the data's
/// half extent, so the system stays well conditioned.
fn scaling(points: &[Pose<2>]) -> (Pose<2>, f64) {
    let n = points.len() as f64;
    let centre = points.iter().fold(Pose::<2>::zeros(), |a, p| a + p) / n;
    let extent = points.iter().map(|p| (p - centre).norm()).fold(0.0, f64::max);
    (centre, extent.max(1.0))
}

struct TpsSystem {
    k: DMatrix<f64>,
    p: DMatrix<f64>,
}

fn tps_system(xi: &[Pose<2>]) -> TpsSystem {
    let n = xi.len();
    let k = DMatrix::from_fn(n, n, |i, j| thin_plate_kernel((xi[i] - xi[j]).norm_squared()));
    let p = DMatrix::from_fn(n, 3, |i, c| match c {
        0 => 1.0,
        1 => xi[i].x,
        _ => xi[i].y,
    });
    TpsSystem { k, p }
}

/// Solves [K + nλI, P; Pᵀ, 0] [w; a] = [z; 0] for both components.
fn tps_solve(
    sys: &TpsSystem,
    z: &DMatrix<f64>,
    lambda: f64,
) -> Result<(DMatrix<f64>, DMatrix<f64>), MapError> {
    let n = sys.k.nrows();
    let mut a = DMatrix::zeros(n + 3, n + 3);
    a.view_mut((0, 0), (n, n))
        .copy_from(&(&sys.k + DMatrix::identity(n, n) * (n as f64 * lambda)));
    a.view_mut((0, n), (n, 3)).copy_from(&sys.p);
    a.view_mut((n, 0), (3, n)).copy_from(&sys.p.transpose());
    let mut rhs = DMatrix::zeros(n + 3, z.ncols());
    rhs.view_mut((0, 0), (n, z.ncols())).copy_from(z);
    let sol = a
        .lu()
        .solve(&rhs)
        .ok_or(MapError::Singular("the measured poses lie on a line"))?;
    if sol.iter().any(|v| !v.is_finite()) {
        return Err(MapError::Singular("the measured poses lie on a line"));
    }
    Ok((sol.rows(0, n).into_owned(), sol.rows(n, 3).into_owned()))
}

/// GCV scores of λ for the thin-plate spline, by the eigen-decomposition of Q₂ᵀKQ₂ (Q₂ an
/// orthonormal basis of the complement of P's columns): with c = VᵀQ₂ᵀz,
/// RSS(λ) = Σ (nλ c_k/(Λ_k + nλ))², tr(I − A) = Σ nλ/(Λ_k + nλ).
fn tps_gcv(sys: &TpsSystem, z: &DMatrix<f64>) -> impl Fn(f64) -> f64 {
    let n = sys.k.nrows();
    let mut aug = DMatrix::zeros(n, n + 3);
    aug.view_mut((0, 0), (n, 3)).copy_from(&sys.p);
    aug.view_mut((0, 3), (n, n)).copy_from(&DMatrix::identity(n, n));
    let q = aug.qr().q();
    let q2 = q.columns(3, n - 3).into_owned();
    let b = q2.transpose() * &sys.k * &q2;
    let eig = b.symmetric_eigen();
    let c = eig.eigenvectors.transpose() * q2.transpose() * z;
    let lambdas: DVector<f64> = eig.eigenvalues;
    move |lambda: f64| {
        let nl = n as f64 * lambda;
        let (mut rss, mut tr) = (0.0, 0.0);
        for k in 0..lambdas.len() {
            let f = nl / (lambdas[k] + nl);
            tr += f;
            rss += f * f * (c[(k, 0)].powi(2) + c[(k, 1)].powi(2));
        }
        (rss / (2.0 * n as f64)) / (tr / n as f64).powi(2)
    }
}

fn tps_field(
    centre: Pose<2>,
    scale: f64,
    xi: &[Pose<2>],
    w: &DMatrix<f64>,
    a: &DMatrix<f64>,
    hull: Vec<Pose<2>>,
) -> Result<ThinPlateField, MapError> {
    let weights = (0..xi.len()).map(|i| [w[(i, 0)], w[(i, 1)]]).collect();
    let affine = [
        [a[(0, 0)], a[(1, 0)], a[(2, 0)]],
        [a[(0, 1)], a[(1, 1)], a[(2, 1)]],
    ];
    ThinPlateField::new(centre, scale, xi.to_vec(), weights, affine, hull)
        .ok_or(MapError::Singular("the measured poses span no area"))
}

/// Convex hull, counter-clockwise (Andrew's monotone chain; a dozen lines, not worth a
/// dependency).
pub fn convex_hull(points: &[Pose<2>]) -> Vec<Pose<2>> {
    let mut pts: Vec<Pose<2>> = points.to_vec();
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: &Pose<2>, a: &Pose<2>, b: &Pose<2>| (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
    let mut hull: Vec<Pose<2>> = Vec::with_capacity(2 * pts.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &Pose<2>>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for p in iter {
            while hull.len() >= start + 2 && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
                hull.pop();
            }
            hull.push(*p);
        }
        hull.pop();
    }
    hull
}

/// The thin-plate fit of the forward errors `data` (model pose, error) on any layout.
pub(super) fn fit_scattered(
    data: &[(Pose<2>, Pose<2>)],
    smoothing: Smoothing,
    diagnostics: bool,
) -> Result<(FittedField, FitReport), MapError> {
    if data.len() < 10 {
        return Err(MapError::TooFew {
            method: "scattered",
            needed: 10,
            got: data.len(),
        });
    }
    let us: Vec<Pose<2>> = data.iter().map(|(u, _)| *u).collect();
    check_distinct(&us)?;
    check_spread(&us)?;
    let (centre, scale) = scaling(&us);
    let xi: Vec<Pose<2>> = us.iter().map(|u| (u - centre) / scale).collect();
    let z = DMatrix::from_fn(data.len(), 2, |i, c| data[i].1[c]);
    let sys = tps_system(&xi);
    let lambda = match smoothing {
        Smoothing::Off => 0.0,
        Smoothing::Value(v) | Smoothing::Axes([v, _]) => v,
        Smoothing::Auto => {
            let score = tps_gcv(&sys, &z);
            choose_lambda(score, -12.0, 0.0)
        }
    };
    let (w, a) = tps_solve(&sys, &z, lambda)?;
    let n = data.len();
    let trace = if diagnostics && lambda > 0.0 {
        smoother_trace(&sys, lambda)?
    } else {
        n as f64
    };
    let rss = (&w * (n as f64 * lambda)).norm_squared();
    let hull = convex_hull(&us);
    let field = tps_field(centre, scale, &xi, &w, &a, hull.clone())?;
    let residual_rms_um = rms_um(data.iter().map(|(u, e)| field.error(u) - e));
    if !diagnostics {
        let report = FitReport::without_diagnostics(Method::Scattered, [lambda, lambda], n, residual_rms_um);
        return Ok((FittedField::ThinPlate(field), report));
    }
    let leave_out_rms_um = five_fold_rms_um(data, &xi, &z, lambda, (centre, scale), &hull)?;
    let report = FitReport {
        method: Method::Scattered,
        lambda: [lambda, lambda],
        samples: data.len(),
        residual_rms_um,
        leave_out_rms_um,
        leave_out: "5-fold cross-validation: refit without every fifth pose, error at the poses left out"
            .into(),
        noise_um: noise_estimate(rss, n, trace),
        gaps: scattered_gaps(&us, &field),
    };
    Ok((FittedField::ThinPlate(field), report))
}

/// Refuses two model poses closer than 1 nm: one pose of the map, measured twice.
fn check_distinct(us: &[Pose<2>]) -> Result<(), MapError> {
    for i in 0..us.len() {
        for j in i + 1..us.len() {
            if (us[i] - us[j]).norm() < 1e-9 {
                return Err(MapError::Duplicate { first: i, second: j });
            }
        }
    }
    Ok(())
}

/// The trace of the smoother, tr A = n − nλ tr W, with W the kernel weights for the
/// identity as data (the residual of a fit is nλ w).
fn smoother_trace(sys: &TpsSystem, lambda: f64) -> Result<f64, MapError> {
    let n = sys.k.nrows();
    let (w_id, _) = tps_solve(sys, &DMatrix::identity(n, n), lambda)?;
    Ok(n as f64 - n as f64 * lambda * w_id.trace())
}

/// Leave-out: 5-fold cross-validation (every fifth pose out), refit with the same λ on
/// the scaled poses `xi` (centre and scale as given); the RMS error at the poses left
/// out, µm.
fn five_fold_rms_um(
    data: &[(Pose<2>, Pose<2>)],
    xi: &[Pose<2>],
    z: &DMatrix<f64>,
    lambda: f64,
    (centre, scale): (Pose<2>, f64),
    hull: &[Pose<2>],
) -> Result<f64, MapError> {
    let folds = 5;
    let mut diffs = Vec::with_capacity(data.len());
    for f in 0..folds {
        let train: Vec<usize> = (0..data.len()).filter(|i| i % folds != f).collect();
        let xi_t: Vec<Pose<2>> = train.iter().map(|i| xi[*i]).collect();
        let z_t = DMatrix::from_fn(train.len(), 2, |r, c| z[(train[r], c)]);
        let (w_t, a_t) = tps_solve(&tps_system(&xi_t), &z_t, lambda)?;
        let fold_field = tps_field(centre, scale, &xi_t, &w_t, &a_t, hull.to_vec())?;
        diffs.extend(
            (0..data.len())
                .filter(|i| i % folds == f)
                .map(|i| fold_field.error(&data[i].0) - data[i].1),
        );
    }
    Ok(rms_um(diffs.into_iter()))
}

/// Across the principal direction of the poses, a spread below this fraction of the
/// spread along it is a line: the thin-plate system is then singular or nearly so.
const MIN_RELATIVE_SPREAD: f64 = 1e-3;

/// Refuses model poses that are not finite or span no area: their RMS spread across their
/// principal direction must be at least [`MIN_RELATIVE_SPREAD`] of the spread along it.
fn check_spread(us: &[Pose<2>]) -> Result<(), MapError> {
    if let Some(k) = us.iter().position(|u| !u.iter().all(|v| v.is_finite())) {
        return Err(MapError::Degenerate {
            detail: format!(
                "measured pose {} (1-based) is not finite: {:?}",
                k + 1,
                us[k].as_slice()
            ),
        });
    }
    let n = us.len() as f64;
    let c = us.iter().fold(Pose::<2>::zeros(), |a, p| a + p) / n;
    let second = us
        .iter()
        .fold(Matrix2::zeros(), |a, p| a + (p - c) * (p - c).transpose())
        / n;
    let eig = second.symmetric_eigen();
    let (hi, lo) = if eig.eigenvalues[0] >= eig.eigenvalues[1] {
        (0, 1)
    } else {
        (1, 0)
    };
    let along = eig.eigenvalues[hi].max(0.0).sqrt();
    let across = eig.eigenvalues[lo].max(0.0).sqrt();
    if across >= MIN_RELATIVE_SPREAD * along && along > 0.0 {
        return Ok(());
    }
    let d = eig.eigenvectors.column(hi);
    Err(MapError::Degenerate {
        detail: format!(
            "the {} measured poses lie on a line through ({:.3}, {:.3}) mm in direction ({:.4}, {:.4}): their spread across it is {across:.3e} mm rms against {along:.3e} mm along it (at least {MIN_RELATIVE_SPREAD} of it is needed); a scattered map needs poses that span an area",
            us.len(),
            c.x,
            c.y,
            d[0],
            d[1]
        ),
    })
}

/// The largest empty circle inside the hull, sampled on a 40 × 40 lattice: a gap when its
/// radius exceeds twice the typical neighbour distance.
fn scattered_gaps(us: &[Pose<2>], field: &ThinPlateField) -> Vec<Gap> {
    let nearest = |p: &Pose<2>, skip: Option<usize>| {
        us.iter()
            .enumerate()
            .filter(|(k, _)| Some(*k) != skip)
            .map(|(_, u)| (u - p).norm())
            .fold(f64::INFINITY, f64::min)
    };
    let mut nn: Vec<f64> = us.iter().enumerate().map(|(k, u)| nearest(u, Some(k))).collect();
    nn.sort_by(f64::total_cmp);
    let typical = nn[nn.len() / 2];
    let hull = field.hull();
    let (x0, x1) = hull.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.x), a.1.max(p.x))
    });
    let (y0, y1) = hull.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.y), a.1.max(p.y))
    });
    let mut worst: Option<Gap> = None;
    for i in 0..40 {
        for j in 0..40 {
            let p = Pose::<2>::new(
                x0 + (x1 - x0) * (f64::from(i) + 0.5) / 40.0,
                y0 + (y1 - y0) * (f64::from(j) + 0.5) / 40.0,
            );
            if !field.contains(&p) {
                continue;
            }
            let r = nearest(&p, None);
            if r > 2.0 * typical && worst.is_none_or(|g| r > g.radius) {
                worst = Some(Gap {
                    at: p,
                    radius: r,
                    typical,
                });
            }
        }
    }
    worst.into_iter().collect()
}

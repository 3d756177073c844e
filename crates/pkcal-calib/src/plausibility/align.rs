//! The best similarity transform between two point sets (Umeyama 1991, "Least-squares
//! estimation of transformation parameters between two point patterns", IEEE PAMI 13(4),
//! eq. 40–42; with the scale fixed at 1 it is Kabsch's rigid fit).

use nalgebra::{DMatrix, DVector};

/// `to ≈ scale · rotation · from + offset`, fitted in least squares.
#[derive(Debug, Clone, PartialEq)]
pub struct Similarity {
    /// A proper rotation (det = +1), D×D.
    pub rotation: DMatrix<f64>,
    /// The scale (1 for a rigid fit).
    pub scale: f64,
    /// The offset, mm.
    pub offset: DVector<f64>,
}

impl Similarity {
    /// The rotation angle, rad: the angle of the planar rotation for D = 2, the angle about
    /// the rotation axis for D = 3 (from the trace: cos θ = (tr R − 1)/2), 0 for D = 1.
    #[must_use]
    pub fn angle(&self) -> f64 {
        let r = &self.rotation;
        match r.nrows() {
            0 | 1 => 0.0,
            2 => r[(1, 0)].atan2(r[(0, 0)]),
            d => {
                #[allow(clippy::cast_precision_loss)]
                let others = (d - 3) as f64;
                ((r.trace() - 1.0 - others) / 2.0).clamp(-1.0, 1.0).acos()
            }
        }
    }

    /// The transform applied to a point.
    #[must_use]
    pub fn apply(&self, p: &DVector<f64>) -> DVector<f64> {
        &self.rotation * p * self.scale + &self.offset
    }
}

/// The centroid of the columns.
fn centroid(points: &DMatrix<f64>) -> DVector<f64> {
    #[allow(clippy::cast_precision_loss)]
    let n = points.ncols().max(1) as f64;
    points.column_sum() / n
}

/// The similarity (or, with `with_scale` false, the rigid transform) that best maps the
/// columns of `from` onto those of `to` (both D×n, n ≥ 1). `None` when the SVD fails.
#[must_use]
pub fn fit(from: &DMatrix<f64>, to: &DMatrix<f64>, with_scale: bool) -> Option<Similarity> {
    let d = from.nrows();
    let (cf, ct) = (centroid(from), centroid(to));
    let x = DMatrix::from_fn(d, from.ncols(), |r, c| from[(r, c)] - cf[r]);
    let y = DMatrix::from_fn(d, to.ncols(), |r, c| to[(r, c)] - ct[r]);
    let h = &y * x.transpose();
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    // The reflection that makes the rotation proper (Umeyama eq. 43).
    let mut s = DMatrix::<f64>::identity(d, d);
    if d > 0 && (&u * &v_t).determinant() < 0.0 {
        s[(d - 1, d - 1)] = -1.0;
    }
    let rotation = &u * &s * &v_t;
    let variance = x.norm_squared();
    let scale = if with_scale && variance > 0.0 {
        (DMatrix::from_diagonal(&svd.singular_values) * &s).trace() / variance
    } else {
        1.0
    };
    let offset = &ct - &rotation * &cf * scale;
    Some(Similarity {
        rotation,
        scale,
        offset,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn points() -> DMatrix<f64> {
        DMatrix::from_row_slice(
            3,
            5,
            &[
                1.0, 4.0, -2.0, 0.5, 3.0, //
                0.0, 2.0, 5.0, -1.0, 1.0, //
                2.0, -3.0, 1.0, 0.0, 4.0,
            ],
        )
    }

    #[test]
    fn a_known_similarity_is_recovered() {
        let from = points();
        let r = nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::z_axis(), 0.3)
            * nalgebra::Rotation3::from_axis_angle(&nalgebra::Vector3::x_axis(), 0.2);
        let rm = DMatrix::from_fn(3, 3, |i, j| r.matrix()[(i, j)]);
        let t = DVector::from_vec(vec![10.0, -4.0, 2.5]);
        let to = DMatrix::from_fn(3, 5, |i, c| (&rm * from.column(c) * 2.0)[i] + t[i]);
        let s = fit(&from, &to, true).expect("svd");
        assert!((s.scale - 2.0).abs() < 1e-12, "{}", s.scale);
        assert!((&s.rotation - &rm).norm() < 1e-12);
        assert!((&s.offset - &t).norm() < 1e-11);
        assert!((s.angle() - r.angle()).abs() < 1e-12);
        let rigid = fit(&from, &to, false).expect("svd");
        assert_eq!(rigid.scale, 1.0);
        assert!((&rigid.rotation - &rm).norm() < 1e-12);
    }

    #[test]
    fn a_planar_angle_has_its_sign() {
        let from = DMatrix::from_row_slice(2, 3, &[0.0, 1.0, 0.0, 0.0, 0.0, 1.0]);
        let (s, c) = (-0.5f64).sin_cos();
        let to = DMatrix::from_fn(2, 3, |i, k| {
            let (x, y) = (from[(0, k)], from[(1, k)]);
            if i == 0 { c * x - s * y } else { s * x + c * y }
        });
        let fitted = fit(&from, &to, false).expect("svd");
        assert!((fitted.angle() + 0.5).abs() < 1e-12, "{}", fitted.angle());
    }
}

//! The rank-revealing least-squares fit the local gross-error tests share (the scissor's
//! 2-D one, [`super::local_fit`], and the N-D one, [`super::local_nd`]): coefficients,
//! residuals, every neighbour's leverage and the left-out centre's.

use pkcal_core::nalgebra::DMatrix;

/// A least-squares fit through chosen neighbours.
pub(super) struct Fit {
    pub coefficients: DMatrix<f64>,
    pub residuals: DMatrix<f64>,
    pub hat: Vec<f64>,
    /// h₀ of the centre (the left-out point, at the origin of the local offsets).
    pub centre_leverage: f64,
    pub rank: usize,
}

/// Least squares by SVD, rank-revealing (neighbours in a lower-dimensional set fit a
/// lower-dimensional polynomial instead of failing).
pub(super) fn fit(x: &DMatrix<f64>, z: &DMatrix<f64>) -> Option<Fit> {
    let svd = x.clone().svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let tol = svd.singular_values.max() * 1e-10 * x.nrows() as f64;
    let keep: Vec<usize> = (0..svd.singular_values.len())
        .filter(|&j| svd.singular_values[j] > tol)
        .collect();
    let mut coefficients = DMatrix::zeros(x.ncols(), z.ncols());
    let mut centre_leverage = 0.0;
    let mut hat = vec![0.0; x.nrows()];
    for &j in &keep {
        let (uj, vj, s) = (u.column(j), v_t.row(j).transpose(), svd.singular_values[j]);
        coefficients += &vj * ((uj.transpose() * z) / s);
        // The centre is the origin, x₀ = e₀: its component along vⱼ is vⱼ[0].
        centre_leverage += (vj[0] / s).powi(2);
        for (r, h) in hat.iter_mut().enumerate() {
            *h += uj[r] * uj[r];
        }
    }
    let residuals = z - x * &coefficients;
    Some(Fit {
        coefficients,
        residuals,
        hat,
        centre_leverage,
        rank: keep.len(),
    })
}

//! The adapter between pkcal-core's N-D fields ([`Field`], the map file v2's) and its
//! generic compensation ([`ErrorField`]): pkcal-core has both but no `impl ErrorField<M>
//! for Field<M>`, so the binding supplies it here.

use pkcal_core::Pose;
use pkcal_core::compensation::{ErrorField, PoseJacobian};
use pkcal_core::field::{Field, Region};

/// A [`Field`] as an [`ErrorField`], for `pkcal_core::compensation::compensate`.
#[derive(Debug, Clone)]
pub struct FieldAdapter<const M: usize>(pub Field<M>);

impl<const M: usize> ErrorField<M> for FieldAdapter<M> {
    fn error(&self, u: &Pose<M>) -> Pose<M> {
        self.0.error(u)
    }

    fn error_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, PoseJacobian<M>) {
        match &self.0 {
            Field::TensorSpline(f) => f.error_and_jacobian(u),
            Field::Polyharmonic(f) => f.error_and_jacobian(u),
        }
    }

    fn contains(&self, u: &Pose<M>) -> bool {
        self.0.contains(u)
    }

    fn clamp(&self, u: &Pose<M>) -> Pose<M> {
        self.0.clamp(u)
    }

    /// The clamp onto the region and its derivative. For a box (a tensor spline's knot
    /// span, a polyharmonic field's box) the derivative is diagonal: 1 along the
    /// coordinates left as they are, 0 along the clamped ones. For a convex polygon (2-D
    /// polyharmonic fields) it is the projection onto the edge the point is clamped to,
    /// taken by central differences of the (piecewise linear) clamp.
    fn clamp_and_jacobian(&self, u: &Pose<M>) -> (Pose<M>, PoseJacobian<M>) {
        let c = self.0.clamp(u);
        let is_hull = matches!(&self.0, Field::Polyharmonic(f) if matches!(f.region(), Region::Hull(_)));
        if !is_hull {
            let j = PoseJacobian::<M>::from_fn(|r, k| f64::from(r == k && c[k] == u[k]));
            return (c, j);
        }
        let mut j = PoseJacobian::<M>::zeros();
        for k in 0..M {
            let h = 1e-6 * (1.0 + u[k].abs());
            let (mut up, mut down) = (*u, *u);
            up[k] += h;
            down[k] -= h;
            let column = (self.0.clamp(&up) - self.0.clamp(&down)) / (2.0 * h);
            j.set_column(k, &column);
        }
        (c, j)
    }
}

//! The instrument's frame: a planar rigid transform, and its closed-form fit.

use pkcal_core::Pose;

/// A planar rigid transform from the machine's frame to the instrument's:
/// p_instrument = R(rotation)·p_machine + (tx, ty).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Frame {
    /// Translation along x, mm.
    pub tx: f64,
    /// Translation along y, mm.
    pub ty: f64,
    /// Rotation, rad (counter-clockwise).
    pub rotation: f64,
}

impl Frame {
    /// A machine pose seen in the instrument's frame.
    #[must_use]
    pub fn to_instrument(&self, p: &Pose<2>) -> Pose<2> {
        let (s, c) = self.rotation.sin_cos();
        Pose::<2>::new(c * p.x - s * p.y + self.tx, s * p.x + c * p.y + self.ty)
    }

    /// An instrument reading in the machine's frame (the inverse transform).
    #[must_use]
    pub fn to_machine(&self, p: &Pose<2>) -> Pose<2> {
        let (s, c) = self.rotation.sin_cos();
        let (x, y) = (p.x - self.tx, p.y - self.ty);
        Pose::<2>::new(c * x + s * y, -s * x + c * y)
    }
}

impl Frame {
    /// The rigid transform that best maps `from` onto `to` in least squares (2-D
    /// Procrustes: rotation from the cross-covariance of the centred point sets).
    #[must_use]
    pub fn fit(from: &[Pose<2>], to: &[Pose<2>]) -> Self {
        let n = from.len().min(to.len()).max(1) as f64;
        let cf = from.iter().fold(Pose::<2>::zeros(), |a, p| a + p) / n;
        let ct = to.iter().fold(Pose::<2>::zeros(), |a, p| a + p) / n;
        let (mut sxx, mut sxy) = (0.0, 0.0);
        for (a, b) in from.iter().zip(to) {
            let (u, v) = (a - cf, b - ct);
            sxx += u.x * v.x + u.y * v.y;
            sxy += u.x * v.y - u.y * v.x;
        }
        let rotation = sxy.atan2(sxx);
        let rotated = Frame {
            tx: 0.0,
            ty: 0.0,
            rotation,
        }
        .to_instrument(&cf);
        Frame {
            tx: ct.x - rotated.x,
            ty: ct.y - rotated.y,
            rotation,
        }
    }
}

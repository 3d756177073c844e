//! The effector from the three arm spheres: trilateration, lower root.

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use nalgebra::Vector3;

/// Why three spheres have no lower intersection point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Miss {
    /// Two centres coincide or the three are collinear: the frame is undefined.
    Degenerate,
    /// The spheres do not meet: two of them are this far apart, or the point where their
    /// radical planes cross lies this far outside the first sphere, mm (positive).
    Apart(f64),
    /// A carriage command that is not a finite number.
    NotFinite(f64),
}

/// The lower of the two points at distance sqrt(r2[i]) from the centres c[i], mm.
///
/// In the frame with origin c₀, ex towards c₁ and ey towards c₂ in the centres' plane, the
/// point is c₀ + u ex + v ey ± w ez with u = (r₀² − r₁² + d²)/(2d),
/// v = (r₀² − r₂² + i² + j² − 2 i u)/(2j), w = sqrt(r₀² − u² − v²), where d = |c₁ − c₀|,
/// i and j are the ex and ey coordinates of c₂. Klipper (`mathutil.trilateration`) always
/// takes −w, which is the lower point when the towers a, b, c run counterclockwise, as its
/// defaults do; here the sign is the one that gives the lower point for any order.
#[inline]
pub(crate) fn lower_intersection(c: &[Vector3<f64>; 3], r2: [f64; 3]) -> Result<Vector3<f64>, Miss> {
    // Two spheres apart are looked for only once the frame or the root fails (their
    // square roots stay off the way of every forward solve): spheres that meet in a
    // point are never apart.
    let degenerate = || Err(pair_apart(c, r2).map_or(Miss::Degenerate, Miss::Apart));
    let s21 = c[1] - c[0];
    let s31 = c[2] - c[0];
    let d = s21.norm();
    if !(d > 0.0 && d.is_finite()) {
        return degenerate();
    }
    let ex = s21 / d;
    let i = ex.dot(&s31);
    let towards_third = s31 - ex * i;
    let j2 = towards_third.norm_squared();
    // Collinear centres: the third is (almost) on the line of the first two.
    if !(j2 > 1e-18 * s31.norm_squared()) {
        return degenerate();
    }
    let j = j2.sqrt();
    let ey = towards_third / j;
    let ez = ex.cross(&ey);
    let u = (r2[0] - r2[1] + d * d) / (2.0 * d);
    let v = (r2[0] - r2[2] + i * i + j * j - 2.0 * i * u) / (2.0 * j);
    let w2 = r2[0] - u * u - v * v;
    if !(w2 >= 0.0) {
        return Err(Miss::Apart(
            pair_apart(c, r2).unwrap_or_else(|| u.hypot(v) - r2[0].sqrt()),
        ));
    }
    let w = if ez.z > 0.0 { -w2.sqrt() } else { w2.sqrt() };
    Ok(c[0] + ex * u + ey * v + ez * w)
}

/// How far two of the spheres are apart, mm, if two are: |cᵢ − cⱼ| > rᵢ + rⱼ. The
/// largest coordinate difference decides first, so that centres 10^308 mm apart (whose
/// distance overflows) are apart by a finite gap rather than a degenerate frame.
fn pair_apart(c: &[Vector3<f64>; 3], r2: [f64; 3]) -> Option<f64> {
    [(0, 1), (1, 2), (0, 2)].into_iter().find_map(|(i, j)| {
        let reach = r2[i].sqrt() + r2[j].sqrt();
        let diff = c[i] - c[j];
        let coarse = diff.amax();
        let distance = if coarse > reach { coarse } else { diff.norm() };
        (distance > reach).then_some(distance - reach)
    })
}

/// How far `p` lies on the side of the centres' plane that [`lower_intersection`] takes,
/// mm (negative: on the other side, the upper assembly); `None` for degenerate centres.
pub(crate) fn depth_on_lower_side(c: &[Vector3<f64>; 3], p: &Vector3<f64>) -> Option<f64> {
    let normal = (c[1] - c[0]).cross(&(c[2] - c[0])).try_normalize(0.0)?;
    // lower_intersection steps along −ez when ez points up, else along ez.
    let lower = if normal.z > 0.0 { -normal } else { normal };
    Some((p - c[0]).dot(&lower))
}

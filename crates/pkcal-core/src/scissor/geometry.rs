//! Nominal geometry and workspace of the scissor mechanism (spec sections 1–2).

#[cfg(not(feature = "std"))]
use crate::prelude::*;
use crate::{InvalidModel, KinematicsError, Limit, LimitViolation};

/// Slack of the command limits, mm: 1 nm, far below any machine's resolution and far above
/// the rounding of an inverse kinematics round trip (about 1e-13 mm).
pub const COMMAND_TOLERANCE: f64 = 1e-9;

/// Nominal geometry of the scissor mechanism: every half link has the length l.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Geometry {
    link_length: f64,
    stroke: [f64; 2],
    min_gap: f64,
    min_link_angle: f64,
    // Derived, cached: 2 l cos θ_min (largest slider gap), mm.
    max_gap: f64,
    // Derived, cached (every pose check reads it): the range of x, mm.
    x_range: [f64; 2],
}

impl Geometry {
    /// A validated geometry.
    ///
    /// * `link_length`: l, mm, > 0.
    /// * `stroke`: [s_min, s_max] of both sliders, mm, s_min < s_max.
    /// * `min_gap`: g, the smallest d2 − d1, mm, 0 ≤ g < 2 l cos θ_min and g ≤ s_max − s_min.
    /// * `min_link_angle`: θ_min, rad, in (0, π/2).
    ///
    /// # Errors
    /// [`InvalidModel`] naming the machine-file key and the value.
    pub fn new(
        link_length: f64,
        stroke: [f64; 2],
        min_gap: f64,
        min_link_angle: f64,
    ) -> Result<Self, InvalidModel> {
        let bad = |key, value, reason: String| Err(InvalidModel { key, value, reason });
        for (key, value) in [
            ("link_length", link_length),
            ("stroke", stroke[0]),
            ("stroke", stroke[1]),
            ("min_gap", min_gap),
            ("min_link_angle_deg", min_link_angle.to_degrees()),
        ] {
            if !value.is_finite() {
                return bad(key, value, "must be a finite number".into());
            }
        }
        if link_length <= 0.0 {
            return bad("link_length", link_length, "must be positive (mm)".into());
        }
        if stroke[1] <= stroke[0] {
            return bad(
                "stroke",
                stroke[1],
                format!(
                    "the stroke [{}, {}] is empty: its upper end must exceed its lower end",
                    stroke[0], stroke[1]
                ),
            );
        }
        let deg = min_link_angle.to_degrees();
        if !(min_link_angle > 0.0 && min_link_angle < core::f64::consts::FRAC_PI_2) {
            return bad("min_link_angle_deg", deg, "must lie in (0°, 90°)".into());
        }
        if min_gap < 0.0 {
            return bad("min_gap", min_gap, "must not be negative (mm)".into());
        }
        if min_gap >= 2.0 * link_length {
            return bad(
                "min_gap",
                min_gap,
                format!("must be smaller than 2 l = {} mm", 2.0 * link_length),
            );
        }
        let max_gap = 2.0 * link_length * min_link_angle.cos();
        if min_gap >= max_gap {
            return bad(
                "min_gap",
                min_gap,
                format!("leaves no workspace: it must be smaller than 2 l cos θ_min = {max_gap} mm"),
            );
        }
        if min_gap > stroke[1] - stroke[0] {
            return bad(
                "min_gap",
                min_gap,
                format!(
                    "leaves no workspace: it exceeds the stroke length {} mm",
                    stroke[1] - stroke[0]
                ),
            );
        }
        let mut geometry = Self {
            link_length,
            stroke,
            min_gap,
            min_link_angle,
            max_gap,
            x_range: [0.0; 2],
        };
        geometry.x_range = [
            3.0 * link_length * min_link_angle.sin(),
            geometry.lateral(min_gap).unwrap_or(0.0),
        ];
        Ok(geometry)
    }

    /// The built-in geometry of the paper-2015 scenario (spec section 5): l = 200 mm,
    /// stroke [0, 600] mm, g = 40 mm, θ_min = 5°.
    #[must_use]
    pub fn paper_2015() -> Self {
        Self::new(200.0, [0.0, 600.0], 40.0, 5f64.to_radians())
            .unwrap_or_else(|_| unreachable!("the built-in geometry is valid"))
    }

    /// l, the nominal length of every half link, mm.
    #[must_use]
    pub fn link_length(&self) -> f64 {
        self.link_length
    }
    /// [s_min, s_max], the travel of both sliders, mm.
    #[must_use]
    pub fn stroke(&self) -> [f64; 2] {
        self.stroke
    }
    /// g, the smallest slider gap d2 − d1, mm.
    #[must_use]
    pub fn min_gap(&self) -> f64 {
        self.min_gap
    }
    /// θ_min, the smallest angle between the links and the rail, rad.
    #[must_use]
    pub fn min_link_angle(&self) -> f64 {
        self.min_link_angle
    }
    /// 2 l cos θ_min, the largest slider gap d2 − d1, mm.
    #[must_use]
    pub fn max_gap(&self) -> f64 {
        self.max_gap
    }

    /// Half the slider gap at lateral position x: sqrt(l² − (x/3)²), mm (eqs. 1–2).
    ///
    /// # Errors
    /// [`KinematicsError::Domain`] when |x| > 3 l.
    #[inline]
    pub fn half_gap(&self, x: f64) -> Result<f64, KinematicsError> {
        let u = x / 3.0;
        let l = self.link_length;
        let sq = (l - u) * (l + u);
        if sq >= 0.0 {
            Ok(sq.sqrt())
        } else {
            Err(KinematicsError::Domain {
                what: "x/3 against l",
                value: x,
            })
        }
    }

    /// Lateral position of the end effector for a slider gap `gap` = d2 − d1, mm.
    ///
    /// # Errors
    /// [`KinematicsError::Domain`] when |gap| > 2 l.
    #[inline]
    pub fn lateral(&self, gap: f64) -> Result<f64, KinematicsError> {
        let c = 0.5 * gap;
        let l = self.link_length;
        let sq = (l - c) * (l + c);
        if sq >= 0.0 {
            Ok(3.0 * sq.sqrt())
        } else {
            Err(KinematicsError::Domain {
                what: "(d2 - d1)/2 against l",
                value: gap,
            })
        }
    }

    /// Range of x over the workspace, [3 l sin θ_min, 3 sqrt(l² − g²/4)], mm.
    #[must_use]
    pub fn x_range(&self) -> [f64; 2] {
        self.x_range
    }

    /// Range of y over the workspace, [s_min + g/2, s_max − g/2], mm.
    #[must_use]
    pub fn y_range(&self) -> [f64; 2] {
        [
            self.stroke[0] + 0.5 * self.min_gap,
            self.stroke[1] - 0.5 * self.min_gap,
        ]
    }

    /// The admissible y at lateral position x, [s_min + δ/2, s_max − δ/2] with
    /// δ = 2 sqrt(l² − (x/3)²); `None` outside the x range or where the interval is empty.
    #[must_use]
    pub fn y_bounds_at(&self, x: f64) -> Option<[f64; 2]> {
        let [x0, x1] = self.x_range();
        if !(x >= x0 && x <= x1) {
            return None;
        }
        let half = self.half_gap(x).ok()?;
        let lo = self.stroke[0] + half;
        let hi = self.stroke[1] - half;
        (lo <= hi).then_some([lo, hi])
    }

    /// Area of the workspace in the (x, y) plane, mm², in closed form:
    /// ∫ (S − 2 sqrt(l² − x²/9)) dx over the x where that is positive, S = s_max − s_min.
    #[must_use]
    pub fn area(&self) -> f64 {
        let l = self.link_length;
        let span = self.stroke[1] - self.stroke[0];
        let [mut x0, x1] = self.x_range();
        if span < 2.0 * l {
            // Where δ(x) > S no y fits: start where δ(x) = S.
            let x_fit = 3.0 * ((l - 0.5 * span) * (l + 0.5 * span)).sqrt();
            x0 = x0.max(x_fit);
        }
        if x0 >= x1 {
            return 0.0;
        }
        // Antiderivative of 2 sqrt(l² − x²/9): 3 [u sqrt(l² − u²) + l² asin(u/l)], u = x/3.
        let antiderivative = |x: f64| {
            let u = x / 3.0;
            let root = ((l - u) * (l + u)).max(0.0).sqrt();
            3.0 * (u * root + l * l * (u / l).clamp(-1.0, 1.0).asin())
        };
        span * (x1 - x0) - (antiderivative(x1) - antiderivative(x0))
    }

    /// Whether slider inputs (d1, d2) are admissible (spec section 2). Each limit is
    /// enforced to [`COMMAND_TOLERANCE`], so that the command of a target on the
    /// workspace's boundary is not refused for the rounding of the inverse kinematics.
    ///
    /// # Errors
    /// [`KinematicsError::OutsideWorkspace`] naming the first limit broken.
    pub fn check_command(&self, d1: f64, d2: f64) -> Result<(), KinematicsError> {
        let out = |limit, quantity, value, bound, lower| {
            Err(KinematicsError::OutsideWorkspace(LimitViolation {
                limit,
                quantity,
                value,
                bound,
                lower,
            }))
        };
        if !d1.is_finite() {
            return out(Limit::Finite, "d1", d1, 0.0, true);
        }
        if !d2.is_finite() {
            return out(Limit::Finite, "d2", d2, 0.0, true);
        }
        let tol = COMMAND_TOLERANCE;
        let [s0, s1] = self.stroke;
        if d1 < s0 - tol {
            return out(Limit::StrokeMin, "d1", d1, s0, true);
        }
        if d2 > s1 + tol {
            return out(Limit::StrokeMax, "d2", d2, s1, false);
        }
        if d1 > s1 + tol {
            return out(Limit::StrokeMax, "d1", d1, s1, false);
        }
        if d2 < s0 - tol {
            return out(Limit::StrokeMin, "d2", d2, s0, true);
        }
        let gap = d2 - d1;
        if gap < self.min_gap - tol {
            return out(Limit::MinGap, "d2 - d1", gap, self.min_gap, true);
        }
        if gap > self.max_gap + tol {
            return out(Limit::MinLinkAngle, "d2 - d1", gap, self.max_gap, false);
        }
        Ok(())
    }

    /// Whether commands given row by row (d1, d2 a row) all pass
    /// [`Geometry::check_command`]: the same comparisons, without a branch per command, so
    /// that a batch checks its rows at the cost of a few vector compares. `false` says
    /// nothing of which command or limit ([`Geometry::check_command`] words that), and for
    /// an odd number of values.
    #[must_use]
    pub fn admits_command_rows(&self, rows: &[f64]) -> bool {
        let tol = COMMAND_TOLERANCE;
        let [s0, s1] = self.stroke;
        let (lo, hi) = (s0 - tol, s1 + tol);
        let (gap_lo, gap_hi) = (self.min_gap - tol, self.max_gap + tol);
        let admits = |d1: f64, d2: f64| {
            // With both finite, `!(d < lo)` is `d >= lo`: check_command's tests, negated.
            let gap = d2 - d1;
            d1.is_finite()
                & d2.is_finite()
                & (d1 >= lo)
                & (d1 <= hi)
                & (d2 >= lo)
                & (d2 <= hi)
                & (gap >= gap_lo)
                & (gap <= gap_hi)
        };
        rows.len() % 2 == 0 && rows.chunks_exact(2).fold(true, |ok, q| ok & admits(q[0], q[1]))
    }

    /// Whether a target (x, y) lies in the workspace (spec section 2).
    ///
    /// # Errors
    /// [`KinematicsError::OutsideWorkspace`] naming the first limit broken, in terms of the
    /// target's coordinates.
    pub fn check_pose(&self, x: f64, y: f64) -> Result<(), KinematicsError> {
        let out = |limit, quantity, value, bound, lower| {
            Err(KinematicsError::OutsideWorkspace(LimitViolation {
                limit,
                quantity,
                value,
                bound,
                lower,
            }))
        };
        if !x.is_finite() {
            return out(Limit::Finite, "x", x, 0.0, true);
        }
        if !y.is_finite() {
            return out(Limit::Finite, "y", y, 0.0, true);
        }
        let reach = 3.0 * self.link_length;
        if x > reach {
            return out(Limit::Reach, "x", x, reach, false);
        }
        let [x0, x1] = self.x_range();
        if x < x0 {
            return out(Limit::MinLinkAngle, "x", x, x0, true);
        }
        if x > x1 {
            return out(Limit::MinGap, "x", x, x1, false);
        }
        let half = self.half_gap(x)?;
        let (lo, hi) = (self.stroke[0] + half, self.stroke[1] - half);
        if y < lo {
            return out(Limit::StrokeMin, "y", y, lo, true);
        }
        if y > hi {
            return out(Limit::StrokeMax, "y", y, hi, false);
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invalid_values_name_their_key() {
        let deg5 = 5f64.to_radians();
        let cases = [
            (Geometry::new(0.0, [0.0, 600.0], 40.0, deg5), "link_length"),
            (Geometry::new(-1.0, [0.0, 600.0], 40.0, deg5), "link_length"),
            (Geometry::new(f64::NAN, [0.0, 600.0], 40.0, deg5), "link_length"),
            (Geometry::new(200.0, [600.0, 600.0], 40.0, deg5), "stroke"),
            (Geometry::new(200.0, [0.0, f64::INFINITY], 40.0, deg5), "stroke"),
            (Geometry::new(200.0, [0.0, 600.0], 400.0, deg5), "min_gap"),
            (Geometry::new(200.0, [0.0, 600.0], 399.0, deg5), "min_gap"),
            (Geometry::new(200.0, [0.0, 600.0], -1.0, deg5), "min_gap"),
            (Geometry::new(200.0, [0.0, 30.0], 40.0, deg5), "min_gap"),
            (
                Geometry::new(200.0, [0.0, 600.0], 40.0, 0.0),
                "min_link_angle_deg",
            ),
            (
                Geometry::new(200.0, [0.0, 600.0], 40.0, 90f64.to_radians()),
                "min_link_angle_deg",
            ),
        ];
        for (result, key) in cases {
            let err = result.expect_err("invalid");
            assert_eq!(err.key, key, "{err}");
        }
    }

    #[test]
    fn area_matches_a_fine_riemann_sum() {
        for g in [
            Geometry::paper_2015(),
            Geometry::new(150.0, [10.0, 250.0], 20.0, 0.2).expect("valid"),
        ] {
            let [x0, x1] = g.x_range();
            let n = 200_000;
            let dx = (x1 - x0) / n as f64;
            let sum: f64 = (0..n)
                .map(|i| {
                    let x = x0 + (i as f64 + 0.5) * dx;
                    g.y_bounds_at(x).map_or(0.0, |[lo, hi]| hi - lo)
                })
                .sum::<f64>()
                * dx;
            assert!((sum - g.area()).abs() < 1e-6 * g.area(), "{sum} vs {}", g.area());
        }
    }

    #[test]
    fn pose_limits_are_named() {
        let g = Geometry::paper_2015();
        let limit = |x, y| match g.check_pose(x, y) {
            Err(KinematicsError::OutsideWorkspace(v)) => Some((v.limit, v.quantity)),
            Ok(()) => None,
            Err(e) => panic!("{e}"),
        };
        assert_eq!(limit(350.0, 300.0), None);
        assert_eq!(limit(700.0, 300.0), Some((Limit::Reach, "x")));
        assert_eq!(limit(598.0, 300.0), Some((Limit::MinGap, "x")));
        assert_eq!(limit(40.0, 300.0), Some((Limit::MinLinkAngle, "x")));
        assert_eq!(limit(350.0, 100.0), Some((Limit::StrokeMin, "y")));
        assert_eq!(limit(350.0, 590.0), Some((Limit::StrokeMax, "y")));
        assert_eq!(limit(f64::NAN, 300.0), Some((Limit::Finite, "x")));
    }

    #[test]
    fn command_limits_are_named_with_their_excess() {
        let g = Geometry::paper_2015();
        let violation = |d1, d2| match g.check_command(d1, d2) {
            Err(KinematicsError::OutsideWorkspace(v)) => v,
            other => panic!("{other:?}"),
        };
        let v = violation(-2.5, 100.0);
        assert_eq!((v.limit, v.quantity), (Limit::StrokeMin, "d1"));
        assert!((v.excess() - 2.5).abs() < 1e-12);
        assert_eq!(violation(300.0, 610.0).limit, Limit::StrokeMax);
        assert_eq!(violation(300.0, 330.0).limit, Limit::MinGap);
        assert_eq!(violation(100.0, 500.0).limit, Limit::MinLinkAngle);
        assert!(g.check_command(100.0, 300.0).is_ok());
    }
}

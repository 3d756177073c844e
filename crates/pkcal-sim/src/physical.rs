//! A simulated physical machine: the error-parameter model of the real machine plus the
//! errors that no parameter describes ("unmodelled"), which a non-parametric calibration
//! can remove and a parametric one cannot.
//!
//! The models, each a deliberately simple physical law:
//! - **backlash** b_i of slider i (mm): the nut lags the screw by b/2 against the direction
//!   of the last motion, so the slider is at a_i − dir_i·b_i/2; dir starts at +1 (the
//!   machine homes from below).
//! - **sag** s (mm): the platform, a cantilever in x under gravity (−y, along the vertical
//!   rail), drops by s·(x/x_far)², x_far the far end of the workspace.
//! - **thermal growth**: every link grows by the factor α·ΔT (steel: α ≈ 1.2e-5 /K).
//! - **straightness** of the rail: the rail's lateral deviation at travel a is
//!   A·sin(2π a/λ); each slider pivot is offset by it in x.

use pkcal_core::{Command, KinematicsError, Mechanism, Pose, Scissor};

/// The unmodelled errors of a simulated machine (all zero: none).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Unmodelled {
    /// Backlash of slider A and B, mm (≥ 0).
    pub backlash_mm: [f64; 2],
    /// Vertical drop of the platform at the far end of the workspace, mm (≥ 0).
    pub sag_mm: f64,
    /// Temperature rise of the links above the calibration temperature, K.
    pub thermal_delta_t: f64,
    /// Coefficient of thermal expansion of the links, 1/K.
    pub thermal_alpha: f64,
    /// Amplitude of the rail's waviness, mm.
    pub straightness_amplitude_mm: f64,
    /// Wavelength of the rail's waviness, mm (> 0 when the amplitude is not zero).
    pub straightness_wavelength_mm: f64,
}

impl Unmodelled {
    /// Whether there is any unmodelled error.
    #[must_use]
    pub fn is_none(&self) -> bool {
        *self == Self::default()
    }
}

/// A physical machine: it keeps the direction of its last motions for backlash.
#[derive(Debug, Clone)]
pub struct PhysicalMachine {
    machine: Scissor,
    unmodelled: Unmodelled,
    last: Option<Command<2>>,
    direction: [f64; 2],
}

impl PhysicalMachine {
    /// A machine at its home position (both sliders last moved upwards).
    #[must_use]
    pub fn new(machine: Scissor, unmodelled: Unmodelled) -> Self {
        Self {
            machine,
            unmodelled,
            last: None,
            direction: [1.0, 1.0],
        }
    }

    /// The error-parameter model of the machine.
    #[must_use]
    pub fn machine(&self) -> &Scissor {
        &self.machine
    }

    /// Moves to `command` and returns where the end effector really is.
    ///
    /// # Errors
    /// As the real forward kinematics.
    pub fn move_to(&mut self, command: &Command<2>) -> Result<Pose<2>, KinematicsError> {
        if let Some(last) = self.last {
            for k in 0..2 {
                let delta = command[k] - last[k];
                if delta != 0.0 {
                    self.direction[k] = delta.signum();
                }
            }
        }
        self.last = Some(*command);
        self.pose_at(command, self.direction)
    }

    /// Where the end effector is at `command` when the sliders last moved in `direction`
    /// (±1 each).
    ///
    /// # Errors
    /// As the real forward kinematics.
    pub fn pose_at(&self, command: &Command<2>, direction: [f64; 2]) -> Result<Pose<2>, KinematicsError> {
        let u = &self.unmodelled;
        if u.is_none() {
            return self.machine.forward(command);
        }
        let l = self.machine.geometry().link_length();
        let mut p = self.machine.errors().to_array();
        // Backlash: a shift of each slider's zero against the last motion.
        p[2] -= direction[0] * 0.5 * u.backlash_mm[0];
        p[3] -= direction[1] * 0.5 * u.backlash_mm[1];
        // Thermal growth of the six half links (indices 7..13).
        let growth = u.thermal_alpha * u.thermal_delta_t;
        for dl in &mut p[7..13] {
            *dl = (l + *dl) * (1.0 + growth) - l;
        }
        // Rail waviness at each slider's travel a = (1 + s)·d + e.
        if u.straightness_amplitude_mm != 0.0 && u.straightness_wavelength_mm > 0.0 {
            let wave = |a: f64| {
                u.straightness_amplitude_mm
                    * (core::f64::consts::TAU * a / u.straightness_wavelength_mm).sin()
            };
            let a1 = (1.0 + p[4]) * command.x + p[2];
            let a2 = (1.0 + p[5]) * command.y + p[3];
            p[0] += wave(a1);
            p[1] += wave(a2);
        }
        let mut pose = self.machine.with_params(&p).forward(command)?;
        if u.sag_mm != 0.0 {
            let x_far = self.machine.geometry().x_range()[1];
            pose.y -= u.sag_mm * (pose.x / x_far).powi(2);
        }
        Ok(pose)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_unmodelled_error_is_the_model() {
        let m = Scissor::paper_2015();
        let mut phys = PhysicalMachine::new(m, Unmodelled::default());
        let q = Command::<2>::new(120.0, 430.0);
        assert_eq!(phys.move_to(&q).expect("fk"), m.forward(&q).expect("fk"));
    }

    #[test]
    fn backlash_depends_on_the_direction_of_approach() {
        let m = Scissor::paper_2015();
        let b = 0.02;
        let mut phys = PhysicalMachine::new(
            m,
            Unmodelled {
                backlash_mm: [b, b],
                ..Unmodelled::default()
            },
        );
        let q = Command::<2>::new(150.0, 400.0);
        phys.move_to(&Command::<2>::new(140.0, 390.0)).expect("fk");
        let from_below = phys.move_to(&q).expect("fk");
        phys.move_to(&Command::<2>::new(160.0, 410.0)).expect("fk");
        let from_above = phys.move_to(&q).expect("fk");
        // Both sliders shift by b: the end effector moves by b in y (the rail direction).
        assert!(
            ((from_above - from_below).y - b).abs() < 1e-9,
            "{}",
            from_above - from_below
        );
        assert!((from_above - from_below).x.abs() < 1e-9);
    }

    #[test]
    fn sag_grows_with_x_squared_and_thermal_growth_scales_the_links() {
        let m = Scissor::nominal(pkcal_core::Geometry::paper_2015());
        let sag = PhysicalMachine::new(
            m,
            Unmodelled {
                sag_mm: 0.05,
                ..Unmodelled::default()
            },
        );
        let x_far = m.geometry().x_range()[1];
        for x in [150.0, 300.0, 550.0] {
            let q = m.ideal_inverse(&Pose::<2>::new(x, 300.0)).expect("inside");
            let drop = 300.0 - sag.pose_at(&q, [1.0, 1.0]).expect("fk").y;
            assert!((drop - 0.05 * (x / x_far).powi(2)).abs() < 1e-9);
        }
        // Links longer by αΔT: the lateral reach grows by the same factor at a fixed
        // angle, and both sliders' pivots stay: x = 3 sqrt(l'² − c²).
        let warm = PhysicalMachine::new(
            m,
            Unmodelled {
                thermal_delta_t: 10.0,
                thermal_alpha: 1.2e-5,
                ..Unmodelled::default()
            },
        );
        let q = Command::<2>::new(100.0, 400.0);
        let l = 200.0 * (1.0 + 1.2e-4);
        let expected_x = 3.0 * (l * l - 150.0f64 * 150.0).sqrt();
        assert!((warm.pose_at(&q, [1.0, 1.0]).expect("fk").x - expected_x).abs() < 1e-9);
    }

    #[test]
    fn rail_waviness_moves_the_pivots_sideways() {
        let m = Scissor::nominal(pkcal_core::Geometry::paper_2015());
        let (amp, wl) = (0.01, 150.0);
        let wavy = PhysicalMachine::new(
            m,
            Unmodelled {
                straightness_amplitude_mm: amp,
                straightness_wavelength_mm: wl,
                ..Unmodelled::default()
            },
        );
        // Where both sliders sit at crests of the same height, the pivots shift equally and
        // the whole linkage moves by the shift in x.
        let (d1, d2) = (37.5, 337.5);
        let shift = amp * (std::f64::consts::TAU * d1 / wl).sin();
        assert!((shift - amp * (std::f64::consts::TAU * d2 / wl).sin()).abs() < 1e-15);
        let q = Command::<2>::new(d1, d2);
        let dx = wavy.pose_at(&q, [1.0, 1.0]).expect("fk").x - m.forward(&q).expect("fk").x;
        assert!((dx - shift).abs() < 1e-9, "{dx} vs {shift}");
    }
}

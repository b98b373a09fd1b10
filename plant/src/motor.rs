//! Joint actuators: a voltage-driven DC motor with armature dynamics, or an ideal
//! current-controlled (torque) drive.
//!
//! Commands are in **joint sense**: a positive command pushes the joint positive, whatever the
//! sign of the gear ratio (as a real drive's polarity is configured). With `G` the signed gear
//! ratio and `sgn = sign(G)`, the motor turns at `G qd`, and in joint sense
//!
//! ```text
//! L di/dt + R i + Kb |G| qd = v,        tau_joint = |G| Km i
//! ```
//!
//! The motor's terminal voltage and current are `sgn` times the joint-sense ones; the samples
//! report those motor-side values, and joint-side torque.
//!
//! No published armature constants exist for the PUMA 560 motors. The defaults
//! ([`MotorConstants::ASSUMED`]) are assumptions, chosen so that the paper's circle is
//! feasible: Km = Kb = 0.12 N m/A, R = 1 ohm, L = 2 mH, |v| <= 40 V. At 40 V the stall torque
//! on joint 2 is `107.8 * 0.12 * 40 = 518 N m` and the no-load speed of joint 1 is
//! `40 / (0.12 * 62.6) = 5.3 rad/s`, against `pi` rad/s that the circle asks of it.

use crate::error::PlantError;

/// Armature constants of one motor (a scenario file's `[plant.motor]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorConstants {
    /// Torque constant `Km` (N m / A).
    pub km_nm_per_a: f64,
    /// Back-EMF constant `Kb` (V s / rad).
    pub kb_v_s_per_rad: f64,
    /// Armature resistance `R` (ohm).
    pub resistance_ohm: f64,
    /// Armature inductance `L` (H).
    pub inductance_h: f64,
    /// Supply limit: the applied voltage is saturated at `+/- v_max` (V).
    pub v_max_volts: f64,
}

impl MotorConstants {
    /// The project's assumed constants (see the module documentation).
    pub const ASSUMED: Self = Self {
        km_nm_per_a: 0.12,
        kb_v_s_per_rad: 0.12,
        resistance_ohm: 1.0,
        inductance_h: 2e-3,
        v_max_volts: 40.0,
    };
}

impl Default for MotorConstants {
    fn default() -> Self {
        Self::ASSUMED
    }
}

/// Default torque limit of the ideal drive, motor side (N m): the peak motor torque.
pub const DEFAULT_MOTOR_TORQUE_LIMIT_NM: f64 = 0.9;

/// How a joint is driven, and what its command means.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Actuator {
    /// The command is a voltage (V), applied through the armature; saturated at `v_max`.
    Voltage(MotorConstants),
    /// The command is a joint torque (N m), applied at once; saturated at `limit_nm`.
    /// The motor constants only serve to report the current it takes.
    Torque {
        /// Joint-side torque limit (N m), `|G|` times the motor-side limit by default.
        limit_nm: f64,
        /// The motor behind the drive (for the reported current).
        motor: MotorConstants,
    },
}

/// Which unit a command is in: how the joints are driven.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum EffortKind {
    /// Volts.
    Voltage,
    /// Newton metres at the joint.
    Torque,
}

impl Actuator {
    /// The ideal torque drive of a joint with gear ratio `gear_ratio`: its joint-side limit is
    /// `|G|` times the motor-side `limit_motor_nm`.
    pub fn torque(limit_motor_nm: f64, gear_ratio: f64, motor: MotorConstants) -> Self {
        Self::Torque { limit_nm: limit_motor_nm * gear_ratio.abs(), motor }
    }

    /// The unit of this actuator's command.
    pub fn kind(&self) -> EffortKind {
        match self {
            Self::Voltage(_) => EffortKind::Voltage,
            Self::Torque { .. } => EffortKind::Torque,
        }
    }

    /// The motor behind the actuator.
    pub fn motor(&self) -> &MotorConstants {
        match self {
            Self::Voltage(m) | Self::Torque { motor: m, .. } => m,
        }
    }

    /// The command limit: `v_max` for a voltage drive, the torque limit for a torque drive.
    pub fn limit(&self) -> f64 {
        match self {
            Self::Voltage(m) => m.v_max_volts,
            Self::Torque { limit_nm, .. } => *limit_nm,
        }
    }

    /// `command` clamped to the limit, and whether the drive is at its limit: the command was
    /// clamped, or it asked for the limit itself. The second case is the controller's own clamp
    /// to the same limit (`controller.effort_limit`), under which the drive never clamps but is
    /// saturated all the same.
    pub fn saturate(&self, command: f64) -> (f64, bool) {
        let limit = self.limit();
        let applied = command.clamp(-limit, limit);
        (applied, applied.abs() >= limit)
    }

    /// Checks that every constant is finite and positive; `key` names the joint in errors.
    pub fn validate(&self) -> Result<(), PlantError> {
        let m = self.motor();
        let checks: [(&'static str, f64); 5] = [
            ("motor.km_nm_per_a", m.km_nm_per_a),
            ("motor.kb_v_s_per_rad", m.kb_v_s_per_rad),
            ("motor.resistance_ohm", m.resistance_ohm),
            ("motor.inductance_h", m.inductance_h),
            ("motor.v_max_volts", m.v_max_volts),
        ];
        for (key, value) in checks {
            if !(value.is_finite() && value > 0.0) {
                return Err(PlantError::Config { key, value, expected: "finite and > 0" });
            }
        }
        if let Self::Torque { limit_nm, .. } = self
            && !(limit_nm.is_finite() && *limit_nm > 0.0)
        {
            return Err(PlantError::Config {
                key: "torque_limit_motor_nm",
                value: *limit_nm,
                expected: "finite and > 0",
            });
        }
        Ok(())
    }
}

/// Armature current derivative `di/dt` (A/s), joint sense, at applied voltage `v` and joint
/// speed `qd` through a gear of magnitude `gear_abs`.
pub fn current_rate(m: &MotorConstants, gear_abs: f64, v: f64, i: f64, qd: f64) -> f64 {
    inductance_voltage(m, gear_abs, v, i, qd) / m.inductance_h
}

/// `L di/dt` (V): what is left of the applied voltage `v` after the resistance and the back
/// EMF. The emulator multiplies it by a precomputed `1 / L` (no division in the hot loop).
#[inline]
pub fn inductance_voltage(m: &MotorConstants, gear_abs: f64, v: f64, i: f64, qd: f64) -> f64 {
    v - m.resistance_ohm * i - m.kb_v_s_per_rad * gear_abs * qd
}

/// Joint torque (N m) of armature current `i` (joint sense) through a gear of magnitude `gear_abs`.
pub fn joint_torque(m: &MotorConstants, gear_abs: f64, i: f64) -> f64 {
    gear_abs * m.km_nm_per_a * i
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn electrical_steady_state_at_fixed_speed_is_ohms_law_with_back_emf() {
        // Integrate L di/dt = v - R i - Kb |G| qd at a fixed speed until it settles (10 L/R).
        let m = MotorConstants::ASSUMED;
        let (g, v, qd) = (107.815, 24.0, 0.5);
        let dt = 1e-6;
        let mut i = 0.0;
        for _ in 0..20_000 {
            i += dt * current_rate(&m, g, v, i, qd);
        }
        let by_hand = (24.0 - 0.12 * 107.815 * 0.5) / 1.0; // 17.5311 A
        assert!((i - by_hand).abs() < 1e-3, "{i} vs {by_hand}");
        assert!((joint_torque(&m, g, i) - 107.815 * 0.12 * by_hand).abs() < 0.02);
    }

    #[test]
    fn saturation_clamps_and_reports() {
        let a = Actuator::Voltage(MotorConstants::ASSUMED);
        assert_eq!(a.saturate(55.0), (40.0, true));
        assert_eq!(a.saturate(-12.5), (-12.5, false));
        // A command at the limit (the controller's own clamp) is a saturated drive too.
        assert_eq!(a.saturate(-40.0), (-40.0, true));
        assert_eq!(a.saturate(39.999), (39.999, false));
        let t = Actuator::torque(DEFAULT_MOTOR_TORQUE_LIMIT_NM, -62.6111, MotorConstants::ASSUMED);
        assert_eq!(t.limit(), 0.9 * 62.6111);
        assert_eq!(t.kind(), EffortKind::Torque);
    }

    #[test]
    fn bad_constants_are_named() {
        let mut m = MotorConstants::ASSUMED;
        m.inductance_h = 0.0;
        let err = Actuator::Voltage(m).validate().unwrap_err();
        assert!(err.to_string().contains("motor.inductance_h"), "{err}");
        let t = Actuator::Torque { limit_nm: f64::NAN, motor: MotorConstants::ASSUMED };
        assert!(t.validate().unwrap_err().to_string().contains("torque_limit_motor_nm"));
    }
}

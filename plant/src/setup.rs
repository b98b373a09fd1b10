//! The plant's configuration from a checked scenario.

use crate::disturbance::{Disturbance, DisturbanceKind};
use crate::error::PlantError;
use crate::motor::{Actuator, MotorConstants};
use crate::params::DRIVES;
use crate::plant::PlantConfig;
use scenario::{ActuationSpec, DisturbanceKindSpec, Scenario};

impl PlantConfig {
    /// The plant of `scenario`, starting at rest at the scenario's start.
    pub fn from_scenario(scenario: &Scenario) -> Result<Self, PlantError> {
        let p = &scenario.plant;
        let motor = MotorConstants {
            km_nm_per_a: p.km_nm_per_a,
            kb_v_s_per_rad: p.kb_v_s_per_rad,
            resistance_ohm: p.resistance_ohm,
            inductance_h: p.inductance_h,
            v_max_volts: p.v_max_volts,
        };
        let mut config = Self::puma560_voltage(scenario.q0);
        config.actuators = std::array::from_fn(|j| match p.actuation {
            ActuationSpec::Voltage => Actuator::Voltage(motor),
            ActuationSpec::Torque => {
                Actuator::Torque { limit_nm: p.torque_limit_motor_nm * DRIVES[j].gear_ratio.abs(), motor }
            }
        });
        config.substeps = p.substeps;
        config.coulomb_smoothing_rad_s = p.coulomb_smoothing_rad_s;
        for j in 0..3 {
            if !p.end_stops[j] {
                config.end_stops[j] = None;
            }
        }
        for d in &p.disturbances {
            let kind = match d.kind {
                DisturbanceKindSpec::MeasuredPosition => DisturbanceKind::MeasuredPosition,
                DisturbanceKindSpec::JointTorque => DisturbanceKind::JointTorque,
            };
            config.add_disturbance(Disturbance {
                kind,
                amplitude: d.amplitude,
                start_s: d.start_s,
                end_s: d.end_s,
            })?;
        }
        Ok(config)
    }
}

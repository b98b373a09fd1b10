//! The controller's configuration from a checked scenario.

use crate::adaptation::{AdaptationOptions, Law};
use crate::controller::{ControllerConfig, Reading};
use crate::error::ControllerError;
use crate::fuzzy;
use crate::lyapunov::Lyapunov;
use crate::reference::{CirclePhase, Reference};
use scenario::{LawSpec, PhaseSpec, ReadingSpec, ReferenceSpec, Scenario};

/// The reference of a scenario.
pub fn reference(spec: &ReferenceSpec) -> Reference {
    match *spec {
        ReferenceSpec::JointCosine { q0, amplitude, half_period_s } => {
            Reference::JointCosine { q0, amplitude, half_period_s }
        }
        ReferenceSpec::Circle { center, radius_m, rate_rad_s, phase } => Reference::Circle {
            center,
            radius_m,
            rate_rad_s,
            phase: match phase {
                PhaseSpec::Paper => CirclePhase::Paper,
                PhaseSpec::Smoothed { tau_s } => CirclePhase::Smoothed { tau_s },
            },
        },
    }
}

impl ControllerConfig {
    /// The controller of `scenario`.
    pub fn from_scenario(scenario: &Scenario) -> Result<Self, ControllerError> {
        let k = &scenario.controller;
        let theta0 = fuzzy::theta0().map(|t| t * k.theta0_scale);
        Ok(Self {
            period_s: k.period_s,
            law: match k.law {
                LawSpec::Joint => Law::Joint,
                LawSpec::InverseJacobian => Law::InverseJacobian,
                LawSpec::Improved => Law::Improved,
            },
            reading: match k.reading {
                ReadingSpec::Sensor => Reading::Sensor,
                ReadingSpec::Model => Reading::Model,
            },
            a_rad: k.a_rad,
            b_rad_s: k.b_rad_s,
            lyapunov: Lyapunov::solve(k.k1, k.k2, k.q)?,
            gamma: k.gamma,
            theta0: [theta0; 3],
            adapt: k.adapt,
            dh_factors: k.dh_factors,
            reference: reference(&scenario.reference),
            options: AdaptationOptions {
                projection_bound: k.projection_bound,
                sigma: k.sigma,
                dead_zone: k.dead_zone,
            },
        })
    }
}

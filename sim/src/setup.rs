//! A scenario with its plant and controller configurations built.

use controller::ControllerConfig;
use kinematics::{IkBranch, LengthFactors};
use plant::PlantConfig;
use scenario::ScenarioError;

/// A loaded scenario, ready to run: the checked file, and the two configurations made from it.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// Its name (from the file).
    pub name: String,
    /// One line on what it shows.
    pub description: String,
    /// Where it came from.
    pub source: String,
    /// Simulated time (s).
    pub duration_s: f64,
    /// The plant.
    pub plant: PlantConfig,
    /// The controller.
    pub controller: ControllerConfig,
    /// The IK branch of the start and of the joint references.
    pub branch: IkBranch,
    /// Overrides applied.
    pub overrides: Vec<String>,
    /// The checked file.
    pub spec: scenario::Scenario,
}

impl Scenario {
    /// Loads a built-in scenario or a file, with `key=value` overrides.
    pub fn load(name_or_path: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        Self::from_spec(scenario::Scenario::load(name_or_path, overrides)?)
    }

    /// Parses scenario text; `source` names it in errors.
    pub fn parse(source: &str, text: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        Self::from_spec(scenario::Scenario::parse(source, text, overrides)?)
    }

    /// Builds the configurations of a checked scenario.
    pub fn from_spec(spec: scenario::Scenario) -> Result<Self, ScenarioError> {
        let range = |key: &str, e: String| ScenarioError::OutOfRange {
            file: spec.source.clone(),
            key: key.into(),
            value: "(see expected)".into(),
            expected: e,
        };
        let plant = PlantConfig::from_scenario(&spec).map_err(|e| range("plant", e.to_string()))?;
        let controller =
            ControllerConfig::from_scenario(&spec).map_err(|e| range("controller", e.to_string()))?;
        plant::Plant::new(plant.clone()).map_err(|e| range("plant", e.to_string()))?;
        controller::Controller::new(controller.clone()).map_err(|e| range("controller", e.to_string()))?;
        Ok(Self {
            name: spec.name.clone(),
            description: spec.description.clone(),
            source: spec.source.clone(),
            duration_s: spec.duration_s,
            plant,
            controller,
            branch: spec.branch,
            overrides: spec.overrides.clone(),
            spec,
        })
    }

    /// The same scenario with other DH factors in the controller's model (for sweeps).
    pub fn with_dh_factors(&self, factors: LengthFactors) -> Self {
        let mut s = self.clone();
        s.controller.dh_factors = factors;
        s.spec.controller.dh_factors = factors;
        s
    }
}

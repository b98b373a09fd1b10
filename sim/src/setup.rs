//! A scenario as the simulator runs it: the file's sections composed, with the plant's own
//! configuration checked by the plant.

/// A loaded scenario: the controller's and the reference's configuration (`afc`) and the
/// plant's (`plant`), each checked by its owner.
pub type Scenario = scenario::Scenario<plant::PlantConfig>;

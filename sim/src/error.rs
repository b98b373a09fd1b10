//! What the simulator library refuses, typed: the binary turns it into its message.

/// Why a run, a sweep or a gain search could not be made.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The scenario's plant was refused.
    #[error("{file}: {error}")]
    Plant {
        /// The scenario file (or built-in name).
        file: String,
        /// Why.
        error: plant::PlantError,
    },
    /// The scenario's controller was refused.
    #[error("{file}: {error}")]
    Controller {
        /// The scenario file (or built-in name).
        file: String,
        /// Why.
        error: afc::ConfigError,
    },
    /// Trials asked of a sweep that it does not have.
    #[error("trials {start}..{end} of a sweep of {trials}: expected start <= end <= {trials}")]
    TrialsOutOfRange {
        /// The first index asked.
        start: usize,
        /// One past the last.
        end: usize,
        /// The sweep's trials.
        trials: usize,
    },
    /// `tune`'s held-out draws would not be unseen.
    #[error("--holdout-seed {0} must differ from --seed: the held-out set must be unseen")]
    HoldoutSeedReused(u64),
    /// `tune` of a joint-space law.
    #[error(
        "{file}: the {law} law works in joint space, where the DH factors do not enter; tune searches the task-space laws' gains"
    )]
    JointSpaceLaw {
        /// The scenario file.
        file: String,
        /// The law's name.
        law: &'static str,
    },
    /// `tune` with no draws to train or to judge on.
    #[error("--train and --holdout must be at least 1")]
    NoDraws,
    /// The scenario file a tuned scenario is written from does not parse.
    #[error("the scenario file: {0}")]
    ScenarioText(#[from] toml_edit::TomlError),
    /// The scenario file a tuned scenario is written from has no `[controller]` table.
    #[error("the scenario file has no [controller] table")]
    NoControllerTable,
    /// A worker thread of a sweep panicked (a bug).
    #[error("a worker of the sweep panicked")]
    WorkerPanicked,
}

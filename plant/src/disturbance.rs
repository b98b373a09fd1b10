//! Disturbances that scenarios inject into the plant over a time window.

/// Where a disturbance acts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceKind {
    /// Added to the joint positions the plant reports (a sensor fault; the arm does not move).
    MeasuredPosition,
    /// Added to the joint torques acting on the arm (a push; the arm moves).
    JointTorque,
}

/// An additive disturbance, active for `start_s <= t < end_s` (a `[[plant.disturbance]]`).
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbance {
    /// Where it acts.
    pub kind: DisturbanceKind,
    /// Per joint: rad for [`DisturbanceKind::MeasuredPosition`], N m for [`DisturbanceKind::JointTorque`].
    pub amplitude: [f64; 3],
    /// Start of the window (s, plant time), inclusive.
    pub start_s: f64,
    /// End of the window (s, plant time), exclusive.
    pub end_s: f64,
}

impl Disturbance {
    /// Whether the disturbance acts at plant time `t_s`.
    pub fn active_at(&self, t_s: f64) -> bool {
        self.start_s <= t_s && t_s < self.end_s
    }
}

/// Sum of the amplitudes of the disturbances of `kind` active at `t_s`.
pub fn total(disturbances: &[Disturbance], kind: DisturbanceKind, t_s: f64) -> [f64; 3] {
    let mut sum = [0.0; 3];
    for d in disturbances.iter().filter(|d| d.kind == kind && d.active_at(t_s)) {
        for (s, a) in sum.iter_mut().zip(d.amplitude) {
            *s += a;
        }
    }
    sum
}

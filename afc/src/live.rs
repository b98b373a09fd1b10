//! Settings that may change while the controller runs, and why the others may not.
//!
//! A [`Change`] names new values for some of the live settings: the adaptation gain `gamma`,
//! `Q` (and through it `P`), and which joints adapt. [`crate::Controller::change`] checks the
//! configuration it would make exactly as [`crate::Controller::new`] checks one, solves `P`
//! again, and then takes it whole, or refuses it and changes nothing. None of these settings
//! gives the learned rule centres their meaning, so the controller goes on from its learned
//! state. The other settings do, or are fixed when the loop is built: [`fixed_while_running`]
//! says why for each, in words a host can show its user.

use crate::config::Config;

/// New values for some of the live settings; `None` keeps the current one. Field names are the
/// scenario file's keys (`[[events]] set = { gamma = 40 }`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Deserialize, serde::Serialize), serde(deny_unknown_fields))]
pub struct Change {
    /// Adaptation gain `gamma`.
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub gamma: Option<f64>,
    /// `Q` of `Lambda^T P + P Lambda = -Q`: `P` is solved again.
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub q: Option<[[f64; 2]; 2]>,
    /// Which joints adapt (a joint switched off keeps its rule centres where they are).
    #[cfg_attr(feature = "serde", serde(default, skip_serializing_if = "Option::is_none"))]
    pub adapt: Option<[bool; 3]>,
}

/// The keys a [`Change`] can set.
pub const LIVE_KEYS: [&str; 3] = ["gamma", "q", "adapt"];

impl Change {
    /// Whether it sets nothing.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }

    /// `config` with this change made; not yet checked.
    pub fn applied_to(&self, config: &Config) -> Config {
        let mut next = *config;
        if let Some(gamma) = self.gamma {
            next.gamma = gamma;
        }
        if let Some(q) = self.q {
            next.q = q;
        }
        if let Some(adapt) = self.adapt {
            next.adapt = adapt;
        }
        next
    }
}

/// `gamma = 40, q = [[1000, 0], [0, 5]], adapt = [true, false, true]`: the keys it sets, as a
/// scenario's `set` writes them.
impl core::fmt::Display for Change {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        let mut sep = "";
        if let Some(gamma) = self.gamma {
            write!(f, "gamma = {gamma}")?;
            sep = ", ";
        }
        if let Some([[a, b], [c, d]]) = self.q {
            write!(f, "{sep}q = [[{a}, {b}], [{c}, {d}]]")?;
            sep = ", ";
        }
        if let Some([x, y, z]) = self.adapt {
            write!(f, "{sep}adapt = [{x}, {y}, {z}]")?;
        }
        Ok(())
    }
}

/// Why the controller setting `key` (a `[controller]` key, e.g. `a_rad`) cannot change while it
/// runs; `None` for a live key ([`LIVE_KEYS`]) and for a key the configuration does not have.
pub fn fixed_while_running(key: &str) -> Option<&'static str> {
    Some(match key {
        live if LIVE_KEYS.contains(&live) => return None,
        "a_rad" | "b_rad_s" => {
            "the partition's half-widths give the learned rule centres their meaning (each centre is the effort for one region of the error plane)"
        }
        "law" | "reading" => {
            "the learned rule centres were adapted to this law's error signal; another law starts from theta0 (restart with it)"
        }
        "k1" | "k2" => {
            "the rule centres learn the effort that gives the error dynamics of k1 and k2 (eq. 8): others make that learned effort wrong"
        }
        "theta0_scale" => "it sets where the rule centres start, which is behind the running controller",
        "dh_factors" | "estimator" => {
            "the kinematic model is learned state (the estimator's) or fixed at configuration: restore a snapshot, or restart"
        }
        "effort_limit" | "anti_windup" => {
            "the effort limit is the drive's, which the drive enforces: change both in the scenario and restart"
        }
        "period_s" | "max_dt_s" => "the loop's period is fixed when the loop is built",
        "projection_bound" | "sigma" | "dead_zone" => {
            "the adaptation's robustness options are fixed when the controller is built (live: gamma, q, adapt)"
        }
        _ => return None,
    })
}

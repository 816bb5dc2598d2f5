//! The checks of a configuration that need the model: what `params::validate` (ranges and relations
//! between parameters) cannot know without simulating's own arithmetic — how many samples the start
//! sequence and the run take, and when a start can hand over at the earliest. Every configuration
//! that runs passes both: `params::validate`, then [`check`].

use crate::params::validate::inc;
use crate::params::{Config, ConfigError};

/// Refuses a configuration whose run the model cannot hold (more than 2^32 samples) or whose start
/// times out before it could hand over.
pub fn check(cfg: &Config) -> Result<(), ConfigError> {
    if super::start_sequence::run_steps(cfg) > u32::MAX as u64 {
        return Err(inc("sim.t_end_s", cfg.sim.t_end_s, "more than 2^32 samples".into()));
    }
    let timeout = cfg.controller.handover_timeout_s;
    if timeout >= 0.0 {
        let earliest = super::startup::earliest_handover_s(cfg).unwrap_or(0.0);
        if timeout <= earliest {
            return Err(inc(
                "controller.handover_timeout_s",
                timeout,
                format!("must come after the earliest hand-over at {earliest} s"),
            ));
        }
    }
    Ok(())
}

/// `params::validate` and then [`check`]: what every configuration that runs passes.
pub fn validate_runnable(cfg: &Config) -> Result<(), ConfigError> {
    crate::params::validate(cfg)?;
    check(cfg)
}

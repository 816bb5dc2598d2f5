//! The voltage sequences a replay study names: each file read once per sample time (its
//! [`ReplayKey`]), before anything runs, and handed to every instance that replays it.

use super::error::{StudyError, field};
use super::expand::{Plan, ReplayKey};
use crate::io::{read_replay_csv, replay_clamp_note};
use crate::model::Replay;
use crate::params::Config;

impl Plan {
    /// Reads each replay file the study names once, before anything runs.
    pub(super) fn read_replays(&mut self, keys: Vec<ReplayKey>) -> Result<(), StudyError> {
        for key in keys {
            let t_s = f64::from_bits(key.t_s_bits);
            let rows = read_replay_csv(std::path::Path::new(&key.path), t_s)
                .map_err(|m| field("controller.replay_csv", &key.path, m.to_string()))?;
            let u_dc = self
                .variants
                .iter()
                .map(|v| &v.1)
                .find(|c| ReplayKey::of(c).as_ref() == Some(&key))
                .map_or(self.variants[0].1.inverter.u_dc_v, |c| c.inverter.u_dc_v);
            if let Some(note) = replay_clamp_note(&key.path, &rows, u_dc) {
                self.notes.push(note);
            }
            self.replays.push((key, rows));
        }
        Ok(())
    }

    /// The replay sequence an instance's configuration names (empty when it does not replay).
    pub fn replay_for(&self, cfg: &Config) -> &Replay {
        static EMPTY: Replay = Vec::new();
        match ReplayKey::of(cfg) {
            Some(k) => self.replays.iter().find(|(key, _)| *key == k).map_or(&EMPTY, |(_, r)| r),
            None => &EMPTY,
        }
    }
}

//! The journal: one JSON file per finished unit of work, written atomically, so an interrupted
//! run loses at most the units that were in flight, and shards run on other machines can be
//! gathered by copying their files into one directory.

use super::SettingsRecord;
use crate::output;
use anyhow::Context;
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A directory of finished units, `DIR/journal/<key>.json`, plus the settings they were
/// computed with (`DIR/journal/settings.json`).
pub(crate) struct Journal {
    dir: PathBuf,
}

/// File name of a unit key: keys are `/`-separated paths of safe words.
fn file_of(dir: &Path, key: &str) -> PathBuf {
    dir.join(format!("{key}.json"))
}

impl Journal {
    /// The journal under `out`.
    pub(crate) fn at(out: &Path) -> Journal {
        Journal {
            dir: out.join("journal"),
        }
    }

    /// The settings recorded by an earlier run, if any.
    pub(crate) fn settings(&self) -> anyhow::Result<Option<SettingsRecord>> {
        let path = self.dir.join("settings.json");
        match std::fs::read_to_string(&path) {
            // Bad input, as a journal of other settings is: the user chose this `--out`.
            Ok(text) => match serde_json::from_str(&text) {
                Ok(record) => Ok(Some(record)),
                Err(e) => crate::args::usage!(
                    "{} is not a settings record (quick, seed, version): {e}",
                    path.display()
                ),
            },
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
            Err(e) => Err(e).with_context(|| format!("cannot read {}", path.display())),
        }
    }

    /// Records the settings of this run.
    pub(crate) fn record_settings(&self, settings: &SettingsRecord) -> anyhow::Result<()> {
        output::write_json(&self.dir.join("settings.json"), settings)
    }

    /// Every finished unit among `keys`, with its result. A file that does not parse (which an
    /// atomic write never leaves, but a disk or a hand can) is named in a warning, as a record
    /// that fails its unit's check is, and counts as not finished.
    pub(crate) fn finished<'k>(
        &self,
        keys: impl IntoIterator<Item = &'k str>,
    ) -> BTreeMap<String, Value> {
        keys.into_iter()
            .filter_map(|key| {
                let path = file_of(&self.dir, key);
                let text = std::fs::read_to_string(&path).ok()?;
                match serde_json::from_str(&text) {
                    Ok(value) => Some((key.to_string(), value)),
                    Err(e) => {
                        eprintln!(
                            "warning: {} is not JSON ({e}): it is computed again",
                            path.display()
                        );
                        None
                    }
                }
            })
            .collect()
    }

    /// The file that records unit `key`.
    pub(crate) fn file(&self, key: &str) -> PathBuf {
        file_of(&self.dir, key)
    }

    /// Records a finished unit.
    pub(crate) fn record(&self, key: &str, result: &Value) -> anyhow::Result<()> {
        output::write_json(&file_of(&self.dir, key), result)
    }
}

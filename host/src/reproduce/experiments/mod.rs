//! The experiments of the report, each split into units of work.

mod guided;
mod learning;
mod mcts_pool;
mod mcts_sweeps;
mod policies;
mod value_iteration;

use super::{Report, Results, Settings};
use serde_json::Value;
use tinyrl::env::EnvId;

/// One experiment: its units of work, how to compute one, and how to render the results.
pub(crate) trait Experiment: Sync {
    /// Key prefix and progress label, e.g. `"mcts-sweeps"`.
    fn name(&self) -> &'static str;
    /// The keys of its units, `/`-separated safe words (e.g. `gridworld/budget/100/run-3`),
    /// in the order they should be listed.
    fn units(&self, settings: &Settings) -> Vec<String>;
    /// Computes one unit. Must depend only on `settings` and `key`.
    fn compute(&self, settings: &Settings, key: &str) -> anyhow::Result<Value>;
    /// Checks that `value`, read from the journal for unit `key`, is a result this unit
    /// computes: it parses as the unit's record type (no unknown fields) and its lengths
    /// match `settings`. A result that fails is computed again, never rendered.
    ///
    /// # Errors
    ///
    /// What is wrong with `value`.
    fn check(&self, settings: &Settings, key: &str, value: &Value) -> anyhow::Result<()>;
    /// Adds its sections, figures and tables to the report from the results of every
    /// experiment's units (an experiment may draw on another's, as the policy tables do).
    fn render(
        &self,
        settings: &Settings,
        results: &Results,
        report: &mut Report,
    ) -> anyhow::Result<()>;
}

/// Every experiment, in report order.
pub(crate) fn all() -> Vec<Box<dyn Experiment>> {
    vec![
        Box::new(value_iteration::ValueIteration),
        Box::new(mcts_sweeps::MctsSweeps),
        Box::new(mcts_pool::MctsPool),
        Box::new(learning::Learning),
        Box::new(policies::Policies),
        Box::new(guided::Guided),
    ]
}

/// The `N` `/`-separated words of unit key `key`, or an error showing the `shape` it must have.
fn words<'k, const N: usize>(key: &'k str, shape: &str) -> anyhow::Result<[&'k str; N]> {
    let words: Vec<&str> = key.split('/').collect();
    words
        .try_into()
        .map_err(|_| anyhow::anyhow!("'{key}' is not a unit key of the shape {shape}"))
}

/// The environment a key's word names.
fn env_word(word: &str) -> anyhow::Result<EnvId> {
    EnvId::from_name(word).ok_or_else(|| anyhow::anyhow!("unknown environment '{word}' in a key"))
}

/// The whole number after `prefix` in a key's word (`run-3` with prefix `run-`).
fn number_word(word: &str, prefix: &str) -> anyhow::Result<usize> {
    word.strip_prefix(prefix)
        .and_then(|n| n.parse().ok())
        .ok_or_else(|| anyhow::anyhow!("'{word}' in a key is not {prefix}N"))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A key that names an unknown preset or environment is an error naming it, never a
    /// default's result.
    #[test]
    fn unknown_words_in_keys_are_errors() {
        let settings = Settings {
            quick: true,
            seed: 0,
        };
        let cases: [(&dyn Experiment, &str, &str); 6] = [
            (
                &mcts_sweeps::MctsSweeps,
                "gridworld/budget/fast/v0/run-0",
                "'fast'",
            ),
            (
                &mcts_pool::MctsPool,
                "gridworld/fast/keep/p0/chunk-0",
                "'fast'",
            ),
            (
                &mcts_pool::MctsPool,
                "gridworld/best/drop/p0/chunk-0",
                "'drop'",
            ),
            (&policies::Policies, "gridworld/mcts-fast", "'fast'"),
            (&policies::Policies, "maze/mcts-best", "'maze'"),
            (
                &guided::Guided,
                "acrobot-mcts/fast/seed-0/chunk-0",
                "'fast'",
            ),
        ];
        for (experiment, key, named) in cases {
            let error = experiment.compute(&settings, key).unwrap_err().to_string();
            assert!(error.contains(named), "{key}: {error}");
        }
    }

    /// Every unit key an experiment plans parses back (the check reaches the record, which
    /// `null` is not, rather than stopping at the key).
    #[test]
    fn planned_keys_parse() {
        for quick in [true, false] {
            let settings = Settings { quick, seed: 0 };
            for experiment in all() {
                for key in experiment.units(&settings) {
                    let error = experiment.check(&settings, &key, &Value::Null).unwrap_err();
                    assert!(!error.to_string().contains("key"), "{key}: {error}");
                }
            }
        }
    }

    /// The two records the issue tried, an unknown field alone and one beside a real field,
    /// are refused by every unit, so they are computed again and never rendered.
    #[test]
    fn records_with_unknown_fields_are_refused() {
        let settings = Settings {
            quick: true,
            seed: 0,
        };
        let bogus: Value = serde_json::from_str(r#"{"bogus": 1}"#).unwrap();
        let beside: Value = serde_json::from_str(r#"{"return": [1.0], "bogus": 1}"#).unwrap();
        for experiment in all() {
            for key in experiment.units(&settings) {
                for value in [&bogus, &beside] {
                    assert!(
                        experiment.check(&settings, &key, value).is_err(),
                        "{key}: {value}"
                    );
                }
            }
        }
    }

    /// A record each unit computed passes its check, and fails it with one field more.
    #[test]
    fn computed_records_pass_and_an_extra_field_fails() {
        let settings = Settings {
            quick: true,
            seed: 0,
        };
        for experiment in all() {
            let key = experiment.units(&settings)[0].clone();
            let value = experiment.compute(&settings, &key).unwrap();
            experiment.check(&settings, &key, &value).unwrap();
            let text = serde_json::to_string(&value).unwrap();
            let extra = text.replacen('{', r#"{"bogus":1,"#, 1);
            let extra: Value = serde_json::from_str(&extra).unwrap();
            assert!(experiment.check(&settings, &key, &extra).is_err(), "{key}");
        }
    }
}

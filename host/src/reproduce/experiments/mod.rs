//! The experiments of the report, each split into units of work.

mod guided;
mod learning;
mod mcts_pool;
mod mcts_sweeps;
mod policies;
mod value_iteration;

use super::{Report, Results, Settings};
use serde_json::Value;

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

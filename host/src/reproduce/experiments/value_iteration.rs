//! Ground truth: V*(start) and the random policy's value for every grid world.

use super::Experiment;
use crate::commands::solve;
use crate::reproduce::{Report, Results, Settings, result};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use tinyrl::env::EnvId;
use tinyrl::model::{TabularModel, Tolerance, UniformPolicy, evaluate_policy};

pub(crate) struct ValueIteration;

/// One grid world's ground truth, as the journal records it.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Record {
    gamma: f64,
    states: usize,
    iterations: u64,
    v_star_start: f64,
    v_random_start: f64,
}

impl Experiment for ValueIteration {
    fn name(&self) -> &'static str {
        "value-iteration"
    }

    fn units(&self, _: &Settings) -> Vec<String> {
        EnvId::ALL
            .iter()
            .filter(|id| id.grid().is_some())
            .map(|id| id.name().to_string())
            .collect()
    }

    fn compute(&self, _: &Settings, key: &str) -> anyhow::Result<Value> {
        let id =
            EnvId::from_name(key).ok_or_else(|| anyhow::anyhow!("unknown environment {key}"))?;
        let world = id
            .grid()
            .ok_or_else(|| anyhow::anyhow!("{key} is not a grid world"))?;
        let gamma = id.default_gamma();
        let solution = solve::solve(id, gamma, Tolerance::default())?;
        let mut random = vec![0.0; world.num_states()];
        evaluate_policy(
            world,
            gamma,
            &UniformPolicy(4),
            Tolerance::default(),
            &mut random,
        )?;
        let start = world.start_index();
        Ok(serde_json::to_value(Record {
            gamma,
            states: world.num_states(),
            iterations: solution.run.iterations.into(),
            v_star_start: solution.values[start],
            v_random_start: random[start],
        })?)
    }

    fn check(&self, _: &Settings, key: &str, value: &Value) -> anyhow::Result<()> {
        let world = EnvId::from_name(key)
            .and_then(EnvId::grid)
            .ok_or_else(|| anyhow::anyhow!("'{key}' is not a grid world"))?;
        let record = Record::deserialize(value)?;
        anyhow::ensure!(
            record.states == world.num_states(),
            "{} states recorded, {key} has {}",
            record.states,
            world.num_states()
        );
        Ok(())
    }

    fn render(
        &self,
        settings: &Settings,
        results: &Results,
        report: &mut Report,
    ) -> anyhow::Result<()> {
        report.section("Ground truth: value iteration");
        report.text(
            "Every grid world has an exact model, so each policy in this report is also judged by its exact value. \
             V* comes from value iteration to 1e-12 (checked in the tests against an exact linear solve).",
        );
        let rows = self
            .units(settings)
            .iter()
            .filter_map(|env| {
                // Checked against its record type when the journal was read.
                let r = Record::deserialize(result(results, self.name(), env)?).ok()?;
                Some(vec![
                    env.clone(),
                    serde_json::to_string(&r.gamma).ok()?,
                    r.states.to_string(),
                    format!("{:.4}", r.v_star_start),
                    format!("{:.4}", r.v_random_start),
                ])
            })
            .collect();
        report.table(
            "value-iteration",
            "V*(start) and the uniformly random policy's value at the start, at the study's discount factors.",
            &["environment", "γ", "states", "V*(start)", "V_random(start)"],
            rows,
        )?;
        Ok(())
    }
}

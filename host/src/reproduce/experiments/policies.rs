//! Policies against value iteration (the study's Figures 10–21): MCTS policy finding with the
//! study's and the best settings, and the greedy policies the learners end with, drawn side by
//! side as arrow grids, with how many states each gets right and what each is worth exactly.

use super::Experiment;
use super::learning::{self, ALGOS};
use super::mcts_sweeps::{budget_flag, preset_search};
use crate::commands::solve::{Solution, solve};
use crate::commands::train::{GridJudgement, Judgement};
use crate::planning::{POLICY_TOLERANCE, Preset, find_policy};
use crate::plot::{PolicyPanel, policy_svg};
use crate::reproduce::{Report, Results, Settings, result};
use crate::{grid_view, output};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fmt;
use std::str::FromStr;
use tinyrl::env::{EnvId, GridWorld};
use tinyrl::model::{
    DeterministicPolicy, TabularModel, Tolerance, evaluate_policy, reaches_terminal,
};

pub(crate) struct Policies;

const ENVS: [EnvId; 3] = [EnvId::Gridworld, EnvId::CatMonsters, EnvId::CliffWalking];
const PRESETS: [Preset; 2] = [Preset::Study, Preset::Best];

/// The key of one unit: `ENV/mcts-PRESET`, a grid world and a preset.
#[derive(Clone, Copy, Debug, PartialEq)]
struct PolicyKey {
    env: EnvId,
    preset: Preset,
}

impl fmt::Display for PolicyKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/mcts-{}", self.env, self.preset.name())
    }
}

impl FromStr for PolicyKey {
    type Err = anyhow::Error;

    fn from_str(key: &str) -> anyhow::Result<PolicyKey> {
        let [env, preset] = super::words(key, "ENV/mcts-PRESET")?;
        let env = super::env_word(env)?;
        anyhow::ensure!(env.grid().is_some(), "'{key}' names no grid world");
        let preset = preset
            .strip_prefix("mcts-")
            .ok_or_else(|| anyhow::anyhow!("'{key}' is not of the shape ENV/mcts-PRESET"))?;
        Ok(PolicyKey {
            env,
            preset: Preset::from_name(preset)?,
        })
    }
}

/// The policy MCTS finds from every state, as the journal records it.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Record {
    gamma: f64,
    budget: u32,
    /// The chosen action of every state.
    actions: Vec<u8>,
    /// Its exact value at the start (`None`: evaluation did not converge).
    v_start: Option<f64>,
}

/// One drawn policy and how it does.
struct Judged {
    title: String,
    gamma: f64,
    actions: Vec<u8>,
    v_start: Option<f64>,
}

fn exact_start(world: &GridWorld, gamma: f64, actions: &[u8]) -> anyhow::Result<Option<f64>> {
    let mut values = vec![0.0; world.num_states()];
    let run = evaluate_policy(
        world,
        gamma,
        &DeterministicPolicy(actions),
        POLICY_TOLERANCE,
        &mut values,
    )?;
    Ok(run.converged.then(|| values[world.start_index()]))
}

impl Experiment for Policies {
    fn name(&self) -> &'static str {
        "policies"
    }

    fn units(&self, _: &Settings) -> Vec<String> {
        ENVS.iter()
            .flat_map(|&env| PRESETS.map(|preset| PolicyKey { env, preset }.to_string()))
            .collect()
    }

    fn compute(&self, settings: &Settings, key: &str) -> anyhow::Result<Value> {
        let PolicyKey { env, preset } = key.parse()?;
        let world = env
            .grid()
            .ok_or_else(|| anyhow::anyhow!("{env} is not a grid world"))?;
        let plan = preset_search(settings, env, preset).resolve(env)?;
        let found = find_policy(world, &plan, plan.seed, false)?;
        Ok(serde_json::to_value(Record {
            gamma: plan.gamma,
            budget: plan.budget,
            actions: found.actions,
            v_start: found.converged.then(|| found.values[world.start_index()]),
        })?)
    }

    fn check(&self, _: &Settings, key: &str, value: &Value) -> anyhow::Result<()> {
        let PolicyKey { env, .. } = key.parse()?;
        let world = env
            .grid()
            .ok_or_else(|| anyhow::anyhow!("{env} is not a grid world"))?;
        let record = Record::deserialize(value)?;
        anyhow::ensure!(
            record.actions.len() == world.num_states(),
            "{} actions recorded for {} states",
            record.actions.len(),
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
        report.section("Policies against value iteration (Figures 10–21)");
        report.text(
            "Value iteration's optimal actions (ties shown) beside the policy MCTS finds from every state (the study's \
             Algorithm 4) with the study's and the best settings, and the greedy policy of the median run of each \
             learner. Shaded cells: the action is not optimal. Every policy's value is exact, from policy evaluation on \
             the model; MCTS plans with the study's γ for planning, the learners with its γ for learning.",
        );
        let mut rows = Vec::new();
        for env in ENVS {
            let Some(world) = env.grid() else { continue };
            let mut judged = Vec::new();
            for preset in PRESETS {
                let key = PolicyKey { env, preset }.to_string();
                let Some(r) = result(results, self.name(), &key) else {
                    continue;
                };
                // Checked against its record type when the journal was read.
                let r = Record::deserialize(r)?;
                judged.push(Judged {
                    title: format!("MCTS ({}, budget {})", preset.name(), r.budget),
                    gamma: r.gamma,
                    actions: r.actions,
                    v_start: r.v_start,
                });
            }
            for algo in ALGOS {
                let o = learning::outcome(settings, results, env, algo)?;
                let mut median: Vec<&GridJudgement> = o
                    .runs
                    .iter()
                    .filter_map(|r| match &r.judgement {
                        Judgement::Grid(g) => Some(g),
                        Judgement::Acrobot(_) => None,
                    })
                    .collect();
                median.sort_by(|a, b| {
                    let key = |g: &&GridJudgement| g.v_greedy_start.unwrap_or(f64::NEG_INFINITY);
                    key(a).total_cmp(&key(b))
                });
                let Some(g) = median.get(median.len() / 2) else {
                    continue;
                };
                judged.push(Judged {
                    title: format!("{} (median run)", algo.name()),
                    gamma: o.settings.common.gamma,
                    actions: g.greedy.iter().map(|a| a.unwrap_or(0) as u8).collect(),
                    v_start: g.v_greedy_start,
                });
            }
            let solutions: Vec<(f64, Solution)> = {
                let mut gammas: Vec<f64> = judged.iter().map(|j| j.gamma).collect();
                gammas.sort_by(f64::total_cmp);
                gammas.dedup();
                gammas
                    .into_iter()
                    .map(|g| Ok((g, solve(env, g, Tolerance::default())?)))
                    .collect::<anyhow::Result<_>>()?
            };
            let solution_at = |g: f64| solutions.iter().find(|(s, _)| *s == g).map(|(_, s)| s);
            let n = world.num_states();
            let live = || (0..n).filter(|&s| !world.is_terminal_index(s));
            let mut panels = Vec::new();
            if let Some((g, vi)) = solutions.first() {
                panels.push(PolicyPanel {
                    title: format!("value iteration (γ {g})"),
                    world,
                    actions: vi.optimal.clone(),
                    flagged: vec![false; n],
                });
            }
            for j in &judged {
                let Some(vi) = solution_at(j.gamma) else {
                    continue;
                };
                let panel = PolicyPanel::judged(
                    j.title.clone(),
                    world,
                    |s| j.actions.get(s).map(|&a| usize::from(a)),
                    &vi.optimal,
                );
                let states = live().count();
                let optimal = states - panel.flagged.iter().filter(|&&f| f).count();
                panels.push(panel);
                let v_star = vi.values[world.start_index()];
                let v = j.v_start.or(exact_start(world, j.gamma, &j.actions)?);
                let mut reach = vec![false; n];
                reaches_terminal(world, &DeterministicPolicy(&j.actions), &mut reach)?;
                let ending = live().filter(|&s| reach[s]).count();
                rows.push(vec![
                    env.to_string(),
                    j.title.clone(),
                    j.gamma.to_string(),
                    format!("{optimal}/{states}"),
                    v.map_or("does not reach the goal (γ = 1)".into(), |v| {
                        format!("{v:.4}")
                    }),
                    format!("{v_star:.4}"),
                    if ending == states {
                        "every state".into()
                    } else {
                        format!("{ending} of {states} states")
                    },
                ]);
            }
            let caption = format!(
                "{env}: value iteration beside MCTS policy finding and the learners' greedy policies; shaded cells pick a \
                 non-optimal action. MCTS seed {}; `tinyrl policy --env {env} --preset study|best --seed {}{}` draws the MCTS \
                 panels.",
                settings.seed,
                settings.seed,
                budget_flag(settings, env)
            );
            let svg = policy_svg(&format!("{env}: policies"), &panels);
            let mut header = vec!["state".to_string(), "row".into(), "col".into()];
            header.extend(panels.iter().map(|p| p.title.clone()));
            let table: Vec<Vec<String>> = (0..n)
                .filter(|&s| !world.is_terminal_index(s))
                .filter_map(|s| {
                    let cell = world.cell_of(s)?;
                    let mut row = vec![s.to_string(), cell.row.to_string(), cell.col.to_string()];
                    row.extend(
                        panels
                            .iter()
                            .map(|p| grid_view::action_names(p.actions[s]).join("|")),
                    );
                    Some(row)
                })
                .collect();
            let header: Vec<&str> = header.iter().map(String::as_str).collect();
            let csv = output::csv_bytes(&header, &table)?;
            report.figure(
                &format!("policies-{env}"),
                &svg,
                &caption,
                &[(format!("policies-{env}.csv"), csv)],
            )?;
        }
        report.table(
            "policies",
            "Each policy's agreement with value iteration (states where it picks an optimal action), its exact value at \
             the start against V*(start) at the same γ, and the states from which it reaches a terminal state (a policy \
             that loops somewhere can still look fine from the start).",
            &["environment", "policy", "γ", "optimal actions", "V(start)", "V*(start)", "ends from"],
            rows,
        )?;
        Ok(())
    }
}

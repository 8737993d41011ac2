//! What the study lacks: MCTS on Acrobot guided by what Actor-Critic(λ) learned — the critic
//! as the leaf value, the actor as the PUCT prior — with no hand-made heuristic, against
//! random rollouts (the study) and the pump leaf (the best hand-made settings).

use super::Experiment;
use super::learning;
use crate::commands::train::{Algo, Judgement, run_one};
use crate::planning::{ACROBOT_BEST_BUDGET, PUMP_STEPS, Plan, Preset, SearchArgs, episode};
use crate::reproduce::{Report, Results, Settings, result};
use crate::stats::mean_interval;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fmt;
use std::str::FromStr;
use tinyrl::env::{Acrobot, AcrobotState, EnvId, Environment, Episode};
use tinyrl::features::Features;
use tinyrl::mcts::{
    Backup, Heuristic, Mcts, Node, PolicyPrior, Settings as SearchSettings, Tree, WhenFull,
};
use tinyrl::policy::{LinearValue, SoftmaxPolicy};

pub(crate) struct Guided;

/// One chunk of a plain MCTS row, as the journal records it: its episodes' returns.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Chunk {
    returns: Vec<f64>,
}

/// One trained run's guided episodes: their returns and mean.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Run {
    returns: Vec<f64>,
    mean: f64,
}

pub(crate) const NAME: &str = "guided-mcts";

/// The guided search: the study's Acrobot budget of 500, Bellman backups (Acrobot is
/// deterministic), values normalised so PUCT's c needs no reward scale.
pub(crate) const SEARCH: SearchSettings = SearchSettings {
    budget: 500,
    depth: 200,
    c: 1.5,
    gamma: 1.0,
    normalize: true,
    backup: Backup::Bellman,
    when_full: WhenFull::Keep,
};

/// Episodes each trained run plays with the guided search: at least 100 in all in a full run.
pub(crate) fn episodes(settings: &Settings) -> u32 {
    if settings.quick {
        1
    } else {
        100u32.div_ceil(learning::runs(settings))
    }
}

/// Base seeds (offsets from the report's) and episodes per seed of the plain MCTS rows:
/// 2 × 100 in a full run, so each mean carries a 95 % interval.
const MCTS_SEEDS: u64 = 2;
fn mcts_episodes(settings: &Settings) -> usize {
    if settings.quick { 4 } else { 100 }
}
/// Episodes per unit of the plain MCTS rows.
const CHUNK: usize = 4;
const PRESETS: [Preset; 2] = [Preset::Study, Preset::Best];

/// The key of one unit: a guided run, `acrobot/run-R`, or a chunk of plain MCTS episodes,
/// `acrobot-mcts/PRESET/seed-K/chunk-C`.
#[derive(Clone, Copy, Debug, PartialEq)]
enum GuidedKey {
    Run(u32),
    Mcts {
        preset: Preset,
        seed: u64,
        chunk: usize,
    },
}

impl fmt::Display for GuidedKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            GuidedKey::Run(run) => write!(f, "acrobot/run-{run}"),
            GuidedKey::Mcts {
                preset,
                seed,
                chunk,
            } => write!(
                f,
                "acrobot-mcts/{}/seed-{seed}/chunk-{chunk}",
                preset.name()
            ),
        }
    }
}

impl FromStr for GuidedKey {
    type Err = anyhow::Error;

    fn from_str(key: &str) -> anyhow::Result<GuidedKey> {
        if let Some(run) = key.strip_prefix("acrobot/") {
            let run = super::number_word(run, "run-")?;
            return Ok(GuidedKey::Run(u32::try_from(run)?));
        }
        let shape = "acrobot/run-R or acrobot-mcts/PRESET/seed-K/chunk-C";
        let ["acrobot-mcts", preset, seed, chunk] = super::words(key, shape)? else {
            anyhow::bail!("'{key}' is not a unit key of the shape {shape}");
        };
        Ok(GuidedKey::Mcts {
            preset: Preset::from_name(preset)?,
            seed: super::number_word(seed, "seed-")? as u64,
            chunk: super::number_word(chunk, "chunk-")?,
        })
    }
}

/// The plain MCTS search of `preset` on Acrobot for base seed offset `k`: the preset's budget
/// (30 in a quick run).
fn mcts_plan(settings: &Settings, preset: Preset, k: u64) -> anyhow::Result<Plan> {
    let mut search = SearchArgs::preset(preset, settings.seed + k);
    if settings.quick {
        search.budget = Some(30);
    }
    search.resolve(EnvId::Acrobot)
}

/// Trains run `run` of AC(λ) with the report's settings, then plays `episodes` episodes on
/// Acrobot acting by MCTS guided by its critic and actor; returns each episode's return.
fn play(settings: &Settings, run: u32) -> anyhow::Result<Vec<f64>> {
    let train = learning::train_settings(settings, EnvId::Acrobot, Algo::ActorCriticLambda);
    let trained = run_one(&train, run)?;
    let acrobot = Acrobot::default();
    let coder = train
        .tiles
        .ok_or_else(|| anyhow::anyhow!("acrobot settings have a tile coder"))?;
    let policy = SoftmaxPolicy::new(&trained.theta[..], acrobot.num_actions())?;
    let value = LinearValue::new(&trained.w[..]);
    let leaf = Heuristic(|s: &AcrobotState| f64::from(value.value(&coder.active(s))));
    let prior = PolicyPrior(|s: &AcrobotState, out: &mut [f64]| {
        let p = policy.probabilities(&coder.active(s));
        for (o, p) in out.iter_mut().zip(p.iter()) {
            *o = f64::from(*p);
        }
    });
    let mcts = Mcts::new(&acrobot, SEARCH)?
        .with_evaluator(leaf)
        .with_prior(prior);
    let mut returns = Vec::new();
    for episode in 0..episodes(settings) {
        // Streams apart from training's and evaluation's (`run_one` uses tags 0, 2^62, 2^63).
        let mut rng = tinyrl::rng::stream(
            settings.seed,
            (3 << 61) | (u64::from(run) << 16) | u64::from(episode),
        );
        let start = acrobot.initial_state(&mut rng);
        let mut pool = vec![Node::vacant(start); 2 * SEARCH.budget as usize + 1];
        let mut tree = Tree::new(&mut pool, start)?;
        let mut play = Episode::new(&acrobot, start, acrobot.time_limit());
        let mut total = 0.0;
        while !play.is_over() {
            let action = mcts.search(&mut tree, &mut rng)?.action;
            let step = play.step(action, &mut rng)?;
            total += step.reward;
            if !play.is_over() && !tree.advance(action, &step.state) {
                tree.reset(step.state);
            }
        }
        returns.push(total);
    }
    Ok(returns)
}

impl Experiment for Guided {
    fn name(&self) -> &'static str {
        NAME
    }

    fn units(&self, settings: &Settings) -> Vec<String> {
        let mut keys: Vec<String> = (0..learning::runs(settings))
            .map(|r| GuidedKey::Run(r).to_string())
            .collect();
        for preset in PRESETS {
            for seed in 0..MCTS_SEEDS {
                for chunk in 0..mcts_episodes(settings).div_ceil(CHUNK) {
                    let key = GuidedKey::Mcts {
                        preset,
                        seed,
                        chunk,
                    };
                    keys.push(key.to_string());
                }
            }
        }
        keys
    }

    fn compute(&self, settings: &Settings, key: &str) -> anyhow::Result<Value> {
        let run = match key.parse()? {
            GuidedKey::Mcts {
                preset,
                seed,
                chunk,
            } => {
                // Episodes chunk·CHUNK.. of `tinyrl mcts --env acrobot --preset P --seed S+k`.
                let plan = mcts_plan(settings, preset, seed)?;
                let end = ((chunk + 1) * CHUNK).min(mcts_episodes(settings));
                let returns = (chunk * CHUNK..end)
                    .map(|i| Ok(episode(&Acrobot::default(), &plan, i as u64)?.total))
                    .collect::<anyhow::Result<Vec<f64>>>()?;
                return Ok(serde_json::to_value(Chunk { returns })?);
            }
            GuidedKey::Run(run) => run,
        };
        let returns = play(settings, run)?;
        let mean = returns.iter().sum::<f64>() / returns.len().max(1) as f64;
        Ok(serde_json::to_value(Run { returns, mean })?)
    }

    fn check(&self, settings: &Settings, key: &str, value: &Value) -> anyhow::Result<()> {
        let (recorded, expected) = match key.parse()? {
            GuidedKey::Mcts { chunk, .. } => {
                let total = mcts_episodes(settings);
                let expected = ((chunk + 1) * CHUNK)
                    .min(total)
                    .saturating_sub(chunk * CHUNK);
                (Chunk::deserialize(value)?.returns.len(), expected)
            }
            GuidedKey::Run(_) => {
                let run = Run::deserialize(value)?;
                (run.returns.len(), episodes(settings) as usize)
            }
        };
        anyhow::ensure!(
            recorded == expected,
            "{recorded} returns recorded, not {expected}"
        );
        Ok(())
    }

    fn render(
        &self,
        settings: &Settings,
        results: &Results,
        report: &mut Report,
    ) -> anyhow::Result<()> {
        report.section("Beyond the study: MCTS guided by a learned critic and actor on Acrobot");
        report.text(&format!(
            "MCTS on Acrobot three ways: the study's random rollouts with its budget of 500 iterations a decision; \
             the best hand-made settings ({PUMP_STEPS} steps of the bang-bang energy pump, then the pendulum's \
             energy, as the leaf value, tree reuse, {ACROBOT_BEST_BUDGET} iterations, which cost about what 500 did \
             with the energy alone); and guided by what Actor-Critic(λ) learned in the learning-curve runs — its \
             critic as the leaf value and its actor as the PUCT prior, with Bellman backups and tree reuse, {} \
             iterations, and no hand-made heuristic.",
            SEARCH.budget
        ));
        let rows = acrobot_rows(settings, results)?;
        report.table(
            "acrobot-methods",
            "Mean return per episode on Acrobot-v1 (500-step limit) with its 95 % interval (normal approximation) \
             against published references: Gymnasium's threshold for solving it, and Stable-Baselines3's trained \
             agents (RL Zoo). \"yes\" only when the interval's lower end is above the reference, \"no\" when its upper \
             end is below, \"inside\" otherwise. Plain MCTS: 100 episodes on each of two base seeds \
             (`tinyrl mcts --env acrobot --preset study|best --episodes 100 --seed S`).",
            &[
                "method",
                "mean return",
                "95 % interval",
                "episodes",
                "≥ −100 (Gymnasium threshold)",
                "≥ −83.4 (SB3 A2C)",
                "≥ −76.6 (SB3 DQN)",
                "≥ −73.5 (SB3 PPO)",
            ],
            rows,
        )?;
        Ok(())
    }
}

/// Published Acrobot-v1 returns: Gymnasium's threshold and Stable-Baselines3's RL Zoo agents,
/// in the order of the table's columns.
pub(crate) const ACROBOT_REFERENCES: [(&str, f64); 4] = [
    ("Gymnasium threshold", -100.0),
    ("SB3 A2C", -83.4),
    ("SB3 DQN", -76.6),
    ("SB3 PPO", -73.5),
];

/// Every Acrobot method's returns: plain MCTS with random rollouts and with the pump leaf
/// (2 × 100 episodes), AC(λ)'s greedy policy alone (one evaluation per run), and the guided
/// search.
pub(crate) fn acrobot_methods(
    settings: &Settings,
    results: &Results,
) -> anyhow::Result<Vec<(String, Vec<f64>)>> {
    let runs = learning::runs(settings);
    let (study_plan, best_plan) = (
        mcts_plan(settings, Preset::Study, 0)?,
        mcts_plan(settings, Preset::Best, 0)?,
    );
    let sweep = |preset: Preset| -> Vec<f64> {
        (0..MCTS_SEEDS)
            .flat_map(|seed| {
                (0..mcts_episodes(settings).div_ceil(CHUNK)).filter_map(move |chunk| {
                    let key = GuidedKey::Mcts {
                        preset,
                        seed,
                        chunk,
                    };
                    result(results, NAME, &key.to_string())
                })
            })
            // Every result was checked against its record type when the journal was read.
            .flat_map(|v| Chunk::deserialize(v).map_or(Vec::new(), |c| c.returns))
            .collect()
    };
    let learned: Vec<f64> =
        learning::outcome(settings, results, EnvId::Acrobot, Algo::ActorCriticLambda)
            .map(|o| o.runs)
            .unwrap_or_default()
            .iter()
            .filter_map(|r| match r.judgement {
                Judgement::Acrobot(a) => Some(a.greedy),
                Judgement::Grid(_) => None,
            })
            .collect();
    let guided: Vec<f64> = (0..runs)
        .filter_map(|r| result(results, NAME, &GuidedKey::Run(r).to_string()))
        .flat_map(|v| Run::deserialize(v).map_or(Vec::new(), |r| r.returns))
        .collect();
    let (study, best) = (sweep(Preset::Study), sweep(Preset::Best));
    Ok(vec![
        (
            format!(
                "MCTS, random rollouts (study, budget {})",
                study_plan.budget
            ),
            study,
        ),
        (
            format!(
                "MCTS, pump leaf, tree reuse, {} nodes (best, budget {})",
                best_plan.pool, best_plan.budget
            ),
            best,
        ),
        (
            "AC(λ) greedy policy alone (mean of the runs' evaluations)".into(),
            learned,
        ),
        (
            format!(
                "MCTS guided by AC(λ): critic leaf, actor prior (budget {})",
                SEARCH.budget
            ),
            guided,
        ),
    ])
}

fn acrobot_rows(settings: &Settings, results: &Results) -> anyhow::Result<Vec<Vec<String>>> {
    Ok(acrobot_methods(settings, results)?
        .into_iter()
        .map(|(method, values)| {
            let stats = mean_interval(&values);
            let mut row = vec![
                method,
                stats.map_or("–".into(), |(m, _)| format!("{m:.1}")),
                stats.map_or("–".into(), |(m, h)| {
                    format!("{:.1} to {:.1}", m - h, m + h)
                }),
                values.len().to_string(),
            ];
            row.extend(ACROBOT_REFERENCES.iter().map(|&(_, target)| match stats {
                Some((m, h)) if m - h > target => "yes".to_string(),
                Some((m, h)) if m + h < target => "no".to_string(),
                Some(_) => "inside".to_string(),
                None => "–".to_string(),
            }));
            row
        })
        .collect())
}

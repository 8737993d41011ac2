//! What the study lacks: MCTS on Acrobot guided by what Actor-Critic(λ) learned — the critic
//! as the leaf value, the actor as the PUCT prior — with no hand-made heuristic, against
//! random rollouts (the study) and the energy leaf (the best hand-made settings).

use super::Experiment;
use super::learning;
use crate::commands::train::{Algo, run_one};
use crate::reproduce::{Report, Results, Settings, result};
use serde_json::{Value, json};
use tinyrl::env::{Acrobot, AcrobotState, EnvId, Environment, Episode};
use tinyrl::features::Features;
use tinyrl::mcts::{
    Backup, Heuristic, Mcts, Node, PolicyPrior, Settings as SearchSettings, Tree, WhenFull,
};
use tinyrl::policy::{LinearValue, SoftmaxPolicy};

pub struct Guided;

pub const NAME: &str = "guided-mcts";

/// The guided search: the study's Acrobot budget of 500, Bellman backups (Acrobot is
/// deterministic), values normalised so PUCT's c needs no reward scale.
pub const SEARCH: SearchSettings = SearchSettings {
    budget: 500,
    depth: 200,
    c: 1.5,
    gamma: 1.0,
    normalize: true,
    backup: Backup::Bellman,
    when_full: WhenFull::Keep,
};

/// Episodes each trained run plays with the guided search.
pub fn episodes(settings: &Settings) -> u32 {
    if settings.quick { 1 } else { 4 }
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
    let leaf = Heuristic(|s: &AcrobotState| value.value(&coder.active(s)));
    let prior = PolicyPrior(|s: &AcrobotState, out: &mut [f64]| {
        let p = policy.probabilities(&coder.active(s));
        for (o, p) in out.iter_mut().zip(p.iter()) {
            *o = *p;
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
        (0..learning::runs(settings))
            .map(|r| format!("acrobot/run-{r}"))
            .collect()
    }

    fn compute(&self, settings: &Settings, key: &str) -> anyhow::Result<Value> {
        let run: u32 = key.trim_start_matches("acrobot/run-").parse()?;
        let returns = play(settings, run)?;
        let mean = returns.iter().sum::<f64>() / returns.len().max(1) as f64;
        Ok(json!({ "returns": returns, "mean": mean }))
    }

    fn render(
        &self,
        settings: &Settings,
        results: &Results,
        report: &mut Report,
    ) -> anyhow::Result<()> {
        report.section("Beyond the study: MCTS guided by a learned critic and actor on Acrobot");
        report.text(
            "MCTS on Acrobot with the study's budget of 500 iterations a decision, three ways: the study's random \
             rollouts; the best hand-made settings (the pendulum's energy as the leaf value, tree reuse); and guided by \
             what Actor-Critic(λ) learned in the learning-curve runs — its critic as the leaf value and its actor as \
             the PUCT prior, with Bellman backups and tree reuse, and no hand-made heuristic.",
        );
        let rows = acrobot_rows(settings, results);
        report.table(
            "acrobot-methods",
            "Mean return per episode on Acrobot-v1 (500-step limit) against published references: Gymnasium's \
             threshold for solving it, and Stable-Baselines3's trained agents (RL Zoo).",
            &[
                "method",
                "mean return",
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
pub const ACROBOT_REFERENCES: [(&str, f64); 4] = [
    ("Gymnasium threshold", -100.0),
    ("SB3 A2C", -83.4),
    ("SB3 DQN", -76.6),
    ("SB3 PPO", -73.5),
];

/// The mean of `values`, if any.
fn mean(values: &[f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// Every Acrobot method's mean return and episode count: MCTS with random rollouts and with the
/// energy leaf (the sweeps' budget-500 points), AC(λ)'s greedy policy alone, and the guided search.
pub fn acrobot_methods(
    settings: &Settings,
    results: &Results,
) -> Vec<(String, Option<f64>, usize)> {
    let runs = learning::runs(settings);
    // The largest budget of the Acrobot budget sweep: 500, the study's, in a full run.
    let (index, budget) = super::mcts_sweeps::largest_budget(settings, EnvId::Acrobot);
    let sweep = |preset: &str| -> Vec<f64> {
        (0..super::mcts_sweeps::runs(settings))
            .filter_map(|r| {
                let key = format!("acrobot/budget/{preset}/v{index}/run-{r}");
                result(results, "mcts-sweeps", &key)?["v_policy"].as_f64()
            })
            .collect()
    };
    let learned: Vec<f64> = (0..runs)
        .filter_map(|r| {
            let key = format!("acrobot/actor-critic-lambda/run-{r}");
            result(results, learning::NAME, &key)?["judgement"]["acrobot"]["greedy"].as_f64()
        })
        .collect();
    let guided: Vec<f64> = (0..runs)
        .filter_map(|r| result(results, NAME, &format!("acrobot/run-{r}")))
        .flat_map(|v| v["returns"].as_array().cloned().unwrap_or_default())
        .filter_map(|x| x.as_f64())
        .collect();
    let (study, best) = (sweep("study"), sweep("best"));
    vec![
        (
            format!("MCTS, random rollouts (study, budget {budget})"),
            mean(&study),
            study.len(),
        ),
        (
            format!("MCTS, energy leaf and tree reuse (best, budget {budget})"),
            mean(&best),
            best.len(),
        ),
        (
            "AC(λ) greedy policy alone (mean of the runs' evaluations)".into(),
            mean(&learned),
            learned.len(),
        ),
        (
            format!(
                "MCTS guided by AC(λ): critic leaf, actor prior (budget {})",
                SEARCH.budget
            ),
            mean(&guided),
            guided.len(),
        ),
    ]
}

fn acrobot_rows(settings: &Settings, results: &Results) -> Vec<Vec<String>> {
    acrobot_methods(settings, results)
        .into_iter()
        .map(|(method, value, n)| {
            let mut row = vec![
                method,
                value.map_or("–".into(), |v| format!("{v:.1}")),
                n.to_string(),
            ];
            row.extend(ACROBOT_REFERENCES.iter().map(|&(_, target)| match value {
                Some(v) if v >= target => "yes".to_string(),
                Some(_) => "no".to_string(),
                None => "–".to_string(),
            }));
            row
        })
        .collect()
}

//! Learning curves — return, policy loss, value loss — of REINFORCE with baseline, one-step
//! Actor-Critic and Actor-Critic(λ) on all four environments (the study's Figures 22–25, and
//! Acrobot, which the study lacks), with each final policy judged exactly on the grids.

use super::Experiment;
use crate::commands::train::{
    Algo, Judgement, Medians, Reference, RunOutcome, Settings as TrainSettings, TrainOutcome,
    run_one,
};
use crate::dispatch::AnyEnv;
use crate::plot::{BandChart, band_chart_svg};
use crate::reproduce::{Report, Results, Settings, result};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fmt;
use std::str::FromStr;
use tinyrl::env::EnvId;
use tinyrl::model::TabularModel;
use tinyrl::policy::EpisodeStats;

pub(crate) struct Learning;

/// A learning curve: file stem, what it shows, and the figure of an episode it plots.
type Metric = (&'static str, &'static str, fn(&EpisodeStats) -> f64);

const METRICS: [Metric; 3] = [
    ("return", "episode return", |e| e.total_reward),
    ("policy-loss", "mean policy loss", |e| e.policy_loss),
    ("value-loss", "mean value loss", |e| e.value_loss),
];

pub(crate) const ENVS: [EnvId; 4] = [
    EnvId::Gridworld,
    EnvId::CatMonsters,
    EnvId::CliffWalking,
    EnvId::Acrobot,
];
pub(crate) const ALGOS: [Algo; 3] = [Algo::Reinforce, Algo::ActorCritic, Algo::ActorCriticLambda];
pub(crate) const NAME: &str = "learning";

/// Runs per setting.
pub(crate) fn runs(settings: &Settings) -> u32 {
    if settings.quick { 2 } else { 5 }
}

/// The `tinyrl train` settings of one (environment, algorithm): the tuned defaults, the
/// report's seed, and in quick mode a tenth of the episodes.
pub(crate) fn train_settings(settings: &Settings, env: EnvId, algo: Algo) -> TrainSettings {
    let mut s = TrainSettings::defaults(env, algo);
    s.seed = settings.seed;
    if settings.quick {
        s.episodes = (s.episodes / 10).max(20);
        s.eval = 10;
    }
    s
}

/// The key of one run: `ENV/ALGO/run-R`.
#[derive(Clone, Copy, Debug, PartialEq)]
struct RunKey {
    env: EnvId,
    algo: Algo,
    run: u32,
}

impl fmt::Display for RunKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}/run-{}", self.env, self.algo.name(), self.run)
    }
}

impl FromStr for RunKey {
    type Err = anyhow::Error;

    fn from_str(key: &str) -> anyhow::Result<RunKey> {
        let malformed = || anyhow::anyhow!("'{key}' is not a learning unit: ENV/ALGO/run-R");
        let [env, algo, run] = key.split('/').collect::<Vec<_>>()[..] else {
            return Err(malformed());
        };
        Ok(RunKey {
            env: EnvId::from_name(env).ok_or_else(malformed)?,
            algo: ALGOS
                .into_iter()
                .find(|a| a.name() == algo)
                .ok_or_else(malformed)?,
            run: run
                .strip_prefix("run-")
                .and_then(|r| r.parse().ok())
                .ok_or_else(malformed)?,
        })
    }
}

/// A run as the journal records it: its learning curve, one entry per episode in each list,
/// and its judgement (the weights are not needed by the report).
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RunRecord {
    #[serde(rename = "return")]
    returns: Vec<f64>,
    length: Vec<u32>,
    policy_loss: Vec<f64>,
    value_loss: Vec<f64>,
    truncated: Vec<bool>,
    overflow: Vec<u32>,
    judgement: Judgement,
}

impl RunRecord {
    fn of(outcome: &RunOutcome) -> RunRecord {
        let e = &outcome.episodes;
        RunRecord {
            returns: e.iter().map(|s| s.total_reward).collect(),
            length: e.iter().map(|s| s.length).collect(),
            policy_loss: e.iter().map(|s| s.policy_loss).collect(),
            value_loss: e.iter().map(|s| s.value_loss).collect(),
            truncated: e.iter().map(|s| s.truncated).collect(),
            overflow: e.iter().map(|s| s.overflow).collect(),
            judgement: outcome.judgement.clone(),
        }
    }

    /// Checks that the record is one of `settings`: every list one entry per episode, the
    /// judgement of the environment's kind, a greedy action per grid state.
    fn check(&self, settings: &TrainSettings) -> anyhow::Result<()> {
        let episodes = settings.episodes as usize;
        let lengths = [
            self.returns.len(),
            self.length.len(),
            self.policy_loss.len(),
            self.value_loss.len(),
            self.truncated.len(),
            self.overflow.len(),
        ];
        if lengths.iter().any(|&n| n != episodes) {
            anyhow::bail!("its episode lists have {lengths:?} entries, not {episodes} each");
        }
        match (AnyEnv::of(settings.env), &self.judgement) {
            (AnyEnv::Grid(world), Judgement::Grid(g)) if g.greedy.len() == world.num_states() => {
                Ok(())
            }
            (AnyEnv::Acrobot(_), Judgement::Acrobot(_)) => Ok(()),
            _ => anyhow::bail!("its judgement is not one of {}", settings.env),
        }
    }

    /// The run rebuilt (without its weights, which the report does not need).
    fn outcome(self, run: u32) -> RunOutcome {
        let episodes = (0..self.returns.len())
            .map(|i| EpisodeStats {
                total_reward: self.returns[i],
                length: self.length[i],
                policy_loss: self.policy_loss[i],
                value_loss: self.value_loss[i],
                truncated: self.truncated[i],
                overflow: self.overflow[i],
            })
            .collect();
        RunOutcome {
            run,
            episodes,
            theta: Vec::new(),
            w: Vec::new(),
            judgement: self.judgement,
        }
    }
}

/// Every finished run of (env, algo), as `tinyrl train` would have returned them.
pub(crate) fn outcome(
    settings: &Settings,
    results: &Results,
    env: EnvId,
    algo: Algo,
) -> anyhow::Result<TrainOutcome> {
    let s = train_settings(settings, env, algo);
    let runs = (0..runs(settings))
        .filter_map(|run| {
            let value = result(results, NAME, &RunKey { env, algo, run }.to_string())?;
            // Every result was checked against its record type when the journal was read.
            Some(RunRecord::deserialize(value).ok()?.outcome(run))
        })
        .collect();
    Ok(TrainOutcome {
        reference: Reference::of(&s)?,
        settings: s,
        runs,
    })
}

fn fmt(x: Option<f64>) -> String {
    x.map_or("–".into(), |x| format!("{x:.3}"))
}

impl Experiment for Learning {
    fn name(&self) -> &'static str {
        NAME
    }

    fn units(&self, settings: &Settings) -> Vec<String> {
        let mut keys = Vec::new();
        for env in ENVS {
            for algo in ALGOS {
                for run in 0..runs(settings) {
                    keys.push(RunKey { env, algo, run }.to_string());
                }
            }
        }
        keys
    }

    fn compute(&self, settings: &Settings, key: &str) -> anyhow::Result<Value> {
        let RunKey { env, algo, run } = key.parse()?;
        let outcome = run_one(&train_settings(settings, env, algo), run)?;
        Ok(serde_json::to_value(RunRecord::of(&outcome))?)
    }

    fn check(&self, settings: &Settings, key: &str, value: &Value) -> anyhow::Result<()> {
        let RunKey { env, algo, run: _ } = key.parse()?;
        RunRecord::deserialize(value)?.check(&train_settings(settings, env, algo))
    }

    fn render(
        &self,
        settings: &Settings,
        results: &Results,
        report: &mut Report,
    ) -> anyhow::Result<()> {
        report.section("Learning curves: REINFORCE with baseline, Actor-Critic, Actor-Critic(λ) (Figures 22–25, and Acrobot)");
        report.text(
            "Linear learners over one-hot state features (grids) and tile coding (Acrobot), with the tuned defaults of \
             `tinyrl train` (listed by `tinyrl train --help`). Each curve is the mean over runs with the min–max range \
             shaded; long runs are averaged over windows of episodes, as the x-axis says. The study used deep networks \
             and reported only the grids.",
        );
        let mut rows = Vec::new();
        for env in ENVS {
            let outcomes: Vec<(Algo, TrainOutcome)> = ALGOS
                .iter()
                .map(|&a| Ok((a, outcome(settings, results, env, a)?)))
                .collect::<anyhow::Result<_>>()?;
            for (stem, what, value) in METRICS {
                let mut series = Vec::new();
                let mut x_label = String::from("episode");
                for (algo, o) in &outcomes {
                    let chart = o.curve(what, value);
                    x_label = chart.x_label.clone();
                    series.extend(chart.series.into_iter().map(|mut b| {
                        b.label = algo.name().to_string();
                        b
                    }));
                }
                let chart = BandChart {
                    title: format!("{env}: {what}"),
                    x_label,
                    y_label: what.into(),
                    log_x: false,
                    series,
                };
                let name = format!("learning-{env}-{stem}");
                let data: Vec<(String, Vec<u8>)> = outcomes
                    .iter()
                    .map(|(algo, o)| Ok((format!("learning-{env}-{}.csv", algo.name()), o.csv()?)))
                    .collect::<anyhow::Result<_>>()?;
                let parameters: Vec<String> = outcomes
                    .iter()
                    .map(|(algo, o)| {
                        format!(
                            "{}: {} episodes, {}",
                            algo.name(),
                            o.settings.episodes,
                            o.settings.describe()
                        )
                    })
                    .collect();
                let caption = format!(
                    "{env}: {what} per episode, mean of {} runs per algorithm with the min–max range shaded; seed {}. {}. \
                     Each run is `tinyrl train --algo ALGO --env {env} --seed {}`{}; the CSVs beside the return figure hold \
                     every episode.",
                    runs(settings),
                    settings.seed,
                    parameters.join("; "),
                    settings.seed,
                    if settings.quick {
                        " with a tenth of the episodes (quick run)"
                    } else {
                        ""
                    },
                );
                let data = if stem == "return" { data } else { Vec::new() };
                report.figure(&name, &band_chart_svg(&chart)?, &caption, &data)?;
            }
            for (algo, o) in &outcomes {
                // Acrobot's reference: Gymnasium's threshold for solving it.
                let (v, reference, stochastic) = match o.summary().medians {
                    Medians::Grid {
                        v_greedy_start,
                        v_stochastic_start,
                        ..
                    } => (v_greedy_start, o.v_star_start(), v_stochastic_start),
                    Medians::Acrobot {
                        eval_mean_return_greedy,
                        eval_mean_return_stochastic,
                    } => (
                        eval_mean_return_greedy,
                        Some(-100.0),
                        eval_mean_return_stochastic,
                    ),
                };
                let min = o
                    .runs
                    .iter()
                    .filter_map(|r| match &r.judgement {
                        Judgement::Grid(g) => g.v_greedy_start,
                        Judgement::Acrobot(a) => Some(a.greedy),
                    })
                    .fold(f64::INFINITY, f64::min);
                rows.push(vec![
                    env.to_string(),
                    algo.name().to_string(),
                    o.settings.episodes.to_string(),
                    fmt(v),
                    fmt(min.is_finite().then_some(min)),
                    fmt(stochastic),
                    fmt(reference),
                ]);
            }
        }
        report.table(
            "learning-results",
            "Final policies: on the grids the exact value at the start of the greedy and of the stochastic (softmax) \
             policy, median and worst run, against V*(start) at the learning γ; on Acrobot the mean return of the \
             evaluation episodes, against Gymnasium's threshold of −100.",
            &["environment", "algorithm", "episodes", "greedy (median)", "greedy (worst run)", "stochastic (median)", "reference"],
            rows,
        )?;
        Ok(())
    }
}

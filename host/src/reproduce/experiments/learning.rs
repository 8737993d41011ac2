//! Learning curves — return, policy loss, value loss — of REINFORCE with baseline, one-step
//! Actor-Critic and Actor-Critic(λ) on all four environments (the study's Figures 22–25, and
//! Acrobot, which the study lacks), with each final policy judged exactly on the grids.

use super::Experiment;
use crate::commands::solve;
use crate::commands::train::{
    AcrobotJudgement, Algo, GridJudgement, Judgement, RunOutcome, Settings as TrainSettings,
    TrainOutcome, run_one,
};
use crate::dispatch::AnyEnv;
use crate::plot::{BandChart, band_chart_svg};
use crate::reproduce::{Report, Results, Settings, result};
use serde_json::{Value, json};
use tinyrl::env::EnvId;
use tinyrl::model::Tolerance;
use tinyrl::policy::EpisodeStats;

pub struct Learning;

/// A learning curve: file stem, what it shows, and the figure of an episode it plots.
type Metric = (&'static str, &'static str, fn(&EpisodeStats) -> f64);

const METRICS: [Metric; 3] = [
    ("return", "episode return", |e| e.total_reward),
    ("policy-loss", "mean policy loss", |e| e.policy_loss),
    ("value-loss", "mean value loss", |e| e.value_loss),
];

pub const ENVS: [EnvId; 4] = [
    EnvId::Gridworld,
    EnvId::CatMonsters,
    EnvId::CliffWalking,
    EnvId::Acrobot,
];
pub const ALGOS: [Algo; 3] = [Algo::Reinforce, Algo::ActorCritic, Algo::ActorCriticLambda];
pub const NAME: &str = "learning";

/// Runs per setting.
pub fn runs(settings: &Settings) -> u32 {
    if settings.quick { 2 } else { 5 }
}

/// The `tinyrl train` settings of one (environment, algorithm): the tuned defaults, the
/// report's seed, and in quick mode a tenth of the episodes.
pub fn train_settings(settings: &Settings, env: EnvId, algo: Algo) -> TrainSettings {
    let mut s = TrainSettings::defaults(env, algo);
    s.seed = settings.seed;
    if settings.quick {
        s.episodes = (s.episodes / 10).max(20);
        s.eval = 10;
    }
    s
}

fn algo_of(name: &str) -> anyhow::Result<Algo> {
    ALGOS
        .into_iter()
        .find(|a| a.name() == name)
        .ok_or_else(|| anyhow::anyhow!("unknown algorithm {name}"))
}

fn to_json(outcome: &RunOutcome) -> Value {
    let e = &outcome.episodes;
    let judgement = match &outcome.judgement {
        Judgement::Grid(g) => json!({ "grid": {
            "greedy": g.greedy, "v_greedy_start": g.v_greedy_start,
            "v_stochastic_start": g.v_stochastic_start, "optimal": g.optimal, "states": g.states,
            "ends_everywhere": g.ends_everywhere,
        }}),
        Judgement::Acrobot(a) => {
            json!({ "acrobot": { "stochastic": a.stochastic, "greedy": a.greedy } })
        }
    };
    json!({
        "return": e.iter().map(|s| s.total_reward).collect::<Vec<_>>(),
        "length": e.iter().map(|s| s.length).collect::<Vec<_>>(),
        "policy_loss": e.iter().map(|s| s.policy_loss).collect::<Vec<_>>(),
        "value_loss": e.iter().map(|s| s.value_loss).collect::<Vec<_>>(),
        "truncated": e.iter().map(|s| s.truncated).collect::<Vec<_>>(),
        "overflow": e.iter().map(|s| s.overflow).collect::<Vec<_>>(),
        "judgement": judgement,
    })
}

/// A run rebuilt from its journal entry (without its weights, which the report does not need).
fn from_json(run: u32, value: &Value) -> Option<RunOutcome> {
    let floats = |key: &str| -> Option<Vec<f64>> {
        value[key].as_array()?.iter().map(Value::as_f64).collect()
    };
    let (returns, policy, values) = (
        floats("return")?,
        floats("policy_loss")?,
        floats("value_loss")?,
    );
    let lengths = floats("length")?;
    let overflow = floats("overflow")?;
    let truncated: Vec<bool> = value["truncated"]
        .as_array()?
        .iter()
        .map(|b| b.as_bool().unwrap_or(false))
        .collect();
    let episodes = (0..returns.len())
        .map(|i| EpisodeStats {
            total_reward: returns[i],
            length: lengths[i] as u32,
            policy_loss: policy[i],
            value_loss: values[i],
            truncated: truncated.get(i).copied().unwrap_or(false),
            overflow: overflow[i] as u32,
        })
        .collect();
    let j = &value["judgement"];
    let judgement = if let Some(g) = j.get("grid") {
        Judgement::Grid(GridJudgement {
            greedy: g["greedy"]
                .as_array()?
                .iter()
                .map(|a| a.as_u64().map(|a| a as usize))
                .collect(),
            v_greedy_start: g["v_greedy_start"].as_f64(),
            v_stochastic_start: g["v_stochastic_start"].as_f64(),
            optimal: g["optimal"].as_u64()? as usize,
            states: g["states"].as_u64()? as usize,
            ends_everywhere: g["ends_everywhere"].as_bool()?,
        })
    } else {
        let a = j.get("acrobot")?;
        Judgement::Acrobot(AcrobotJudgement {
            stochastic: a["stochastic"].as_f64()?,
            greedy: a["greedy"].as_f64()?,
        })
    };
    Some(RunOutcome {
        run,
        episodes,
        theta: Vec::new(),
        w: Vec::new(),
        judgement,
    })
}

/// Every finished run of (env, algo), as `tinyrl train` would have returned them.
pub fn outcome(
    settings: &Settings,
    results: &Results,
    env: EnvId,
    algo: Algo,
) -> anyhow::Result<TrainOutcome> {
    let s = train_settings(settings, env, algo);
    let runs = (0..runs(settings))
        .filter_map(|r| {
            from_json(
                r,
                result(results, NAME, &format!("{env}/{}/run-{r}", algo.name()))?,
            )
        })
        .collect();
    let reference = env
        .grid()
        .map(|_| solve::solve(env, s.gamma, Tolerance::default()))
        .transpose()?;
    Ok(TrainOutcome {
        settings: s,
        runs,
        reference,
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
                    keys.push(format!("{env}/{}/run-{run}", algo.name()));
                }
            }
        }
        keys
    }

    fn compute(&self, settings: &Settings, key: &str) -> anyhow::Result<Value> {
        let parts: Vec<&str> = key.split('/').collect();
        let [env, algo, run] = parts[..] else {
            anyhow::bail!("malformed key {key}")
        };
        let env =
            EnvId::from_name(env).ok_or_else(|| anyhow::anyhow!("unknown environment {env}"))?;
        let run: u32 = run.trim_start_matches("run-").parse()?;
        let outcome = run_one(&train_settings(settings, env, algo_of(algo)?), run)?;
        Ok(to_json(&outcome))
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
                let summary = o.summary();
                let m = &summary["medians"];
                let (v, reference, stochastic) = match AnyEnv::of(env) {
                    AnyEnv::Grid(_) => (
                        m["v_greedy_start"].as_f64(),
                        o.v_star_start(),
                        m["v_stochastic_start"].as_f64(),
                    ),
                    AnyEnv::Acrobot(_) => (
                        m["eval_mean_return_greedy"].as_f64(),
                        Some(-100.0),
                        m["eval_mean_return_stochastic"].as_f64(),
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

//! The study's Figures 2–9 — MCTS return vs budget and vs depth on all four environments —
//! with the study's parameters and, beside them, the best documented settings.

use super::Experiment;
use crate::commands::sweep::sweep_unit;
use crate::dispatch::AnyEnv;
use crate::output;
use crate::planning::{Preset, SearchArgs};
use crate::plot::{Band, BandChart, band_chart_svg};
use crate::reproduce::{Report, Results, Settings, result};
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fmt;
use std::str::FromStr;
use tinyrl::env::EnvId;

pub(crate) struct MctsSweeps;

/// The environments of the study's MCTS figures, in its order.
const ENVS: [EnvId; 4] = [
    EnvId::Gridworld,
    EnvId::CliffWalking,
    EnvId::Acrobot,
    EnvId::CatMonsters,
];
const PRESETS: [Preset; 2] = [Preset::Study, Preset::Best];
const VARY: [&str; 2] = ["budget", "depth"];

/// Runs per setting: the study averaged 5.
pub(crate) fn runs(settings: &Settings) -> usize {
    if settings.quick { 2 } else { 5 }
}

/// The swept values for `env`.
fn values(settings: &Settings, env: EnvId, vary: &str) -> Vec<u32> {
    let acrobot = match AnyEnv::of(env) {
        AnyEnv::Grid(_) => false,
        AnyEnv::Acrobot(_) => true,
    };
    match (vary, settings.quick, acrobot) {
        ("budget", false, false) => vec![10, 30, 100, 300, 1000, 3000, 10_000],
        ("budget", false, true) => vec![10, 50, 100, 250, 500],
        ("budget", true, false) => vec![10, 100, 1000],
        ("budget", true, true) => vec![10, 30],
        (_, false, false) if env == EnvId::CliffWalking => vec![10, 25, 50, 75, 100],
        (_, false, false) => vec![25, 50, 100, 150, 200],
        (_, false, true) => vec![10, 25, 50, 100],
        (_, true, false) => vec![10, 50],
        (_, true, true) => vec![10, 25],
    }
}

/// A preset's search options for the report, in quick mode with a budget a tenth of the
/// study's (30 on Acrobot, 1000 on the grids).
pub(super) fn preset_search(settings: &Settings, env: EnvId, preset: Preset) -> SearchArgs {
    let mut search = SearchArgs::preset(preset, settings.seed);
    search.budget = quick_budget(settings, env);
    search
}

/// The budget a quick report searches with on `env`; `None` in a full one (the preset's).
fn quick_budget(settings: &Settings, env: EnvId) -> Option<u32> {
    settings.quick.then_some(match AnyEnv::of(env) {
        AnyEnv::Grid(_) => 1000,
        AnyEnv::Acrobot(_) => 30,
    })
}

/// What a caption's command needs to search as the report did on `env`: ` --budget N` in a
/// quick report, nothing in a full one.
pub(super) fn budget_flag(settings: &Settings, env: EnvId) -> String {
    quick_budget(settings, env).map_or_else(String::new, |b| format!(" --budget {b}"))
}

/// The search options of one sweep point: the preset (see [`preset_search`]) and the swept
/// value.
fn search(settings: &Settings, env: EnvId, preset: Preset, vary: &str, value: u32) -> SearchArgs {
    let mut search = preset_search(settings, env, preset);
    match vary {
        "budget" => search.budget = Some(value),
        _ => search.depth = Some(value),
    }
    search
}

/// The key of one unit: `ENV/VARY/PRESET/vI/run-R`, with `I` the index of the swept value in
/// [`values`].
#[derive(Clone, Copy, Debug, PartialEq)]
struct SweepKey {
    env: EnvId,
    vary: &'static str,
    preset: Preset,
    index: usize,
    run: usize,
}

impl fmt::Display for SweepKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let k = self;
        let preset = k.preset.name();
        write!(
            f,
            "{}/{}/{preset}/v{}/run-{}",
            k.env, k.vary, k.index, k.run
        )
    }
}

impl FromStr for SweepKey {
    type Err = anyhow::Error;

    fn from_str(key: &str) -> anyhow::Result<SweepKey> {
        let [env, vary, preset, index, run] = super::words(key, "ENV/VARY/PRESET/vI/run-R")?;
        Ok(SweepKey {
            env: super::env_word(env)?,
            vary: VARY
                .into_iter()
                .find(|&v| v == vary)
                .ok_or_else(|| anyhow::anyhow!("'{key}' varies '{vary}', not budget or depth"))?,
            preset: Preset::from_name(preset)?,
            index: super::number_word(index, "v")?,
            run: super::number_word(run, "run-")?,
        })
    }
}

/// One run of one sweep point, as the journal records it.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Record {
    /// The swept budget or depth.
    value: u32,
    v_root: f64,
    v_policy: f64,
}

impl Experiment for MctsSweeps {
    fn name(&self) -> &'static str {
        "mcts-sweeps"
    }

    fn units(&self, settings: &Settings) -> Vec<String> {
        let mut keys = Vec::new();
        for env in ENVS {
            for vary in VARY {
                for preset in PRESETS {
                    for index in 0..values(settings, env, vary).len() {
                        for run in 0..runs(settings) {
                            let key = SweepKey {
                                env,
                                vary,
                                preset,
                                index,
                                run,
                            };
                            keys.push(key.to_string());
                        }
                    }
                }
            }
        }
        keys
    }

    fn compute(&self, settings: &Settings, key: &str) -> anyhow::Result<Value> {
        let SweepKey {
            env,
            vary,
            preset,
            index,
            run,
        } = key.parse()?;
        let value = *values(settings, env, vary)
            .get(index)
            .ok_or_else(|| anyhow::anyhow!("'{key}': no value {index} in these settings"))?;
        let plan = search(settings, env, preset, vary, value).resolve(env)?;
        // The unit index of `tinyrl sweep`, so the same command line gives the same numbers.
        let unit = sweep_unit(env, &plan, (index * runs(settings) + run) as u64)?;
        Ok(serde_json::to_value(Record {
            value,
            v_root: unit.v_root,
            v_policy: unit.v_policy,
        })?)
    }

    fn check(&self, settings: &Settings, key: &str, value: &Value) -> anyhow::Result<()> {
        let SweepKey {
            env, vary, index, ..
        } = key.parse()?;
        let swept = values(settings, env, vary).get(index).copied();
        let record = Record::deserialize(value)?;
        anyhow::ensure!(
            Some(record.value) == swept,
            "it was computed for {vary} {}, not {swept:?}",
            record.value
        );
        Ok(())
    }

    fn render(
        &self,
        settings: &Settings,
        results: &Results,
        report: &mut Report,
    ) -> anyhow::Result<()> {
        report.section("MCTS: return vs budget and vs depth (the study's Figures 2–9)");
        report.text(
            "Each point is the mean of the runs, the band their range. \"Estimated V(S0)\" is the study's figure: the mean \
             return of the chosen root action in one search from the start. The true value is what the policy MCTS follows \
             is worth: on the grids the exact value at the start of the policy found by MCTS from every state (policy \
             evaluation on the model), on Acrobot the return of an episode acting by MCTS at every step. The study's \
             parameters come from its captions; \"best\" are the settings documented in the README.",
        );
        let n = runs(settings);
        for env in ENVS {
            for vary in VARY {
                let xs = values(settings, env, vary);
                let x: Vec<f64> = xs.iter().map(|&v| f64::from(v)).collect();
                let mut series = Vec::new();
                let mut rows = Vec::new();
                for preset in PRESETS {
                    let get = |field: fn(&Record) -> f64| -> Vec<Vec<f64>> {
                        (0..n)
                            .map(|run| {
                                (0..xs.len())
                                    .filter_map(|index| {
                                        let key = SweepKey {
                                            env,
                                            vary,
                                            preset,
                                            index,
                                            run,
                                        };
                                        let value = result(results, self.name(), &key.to_string())?;
                                        Record::deserialize(value).ok().as_ref().map(field)
                                    })
                                    .collect()
                            })
                            .collect()
                    };
                    let (root, policy) = (get(|r| r.v_root), get(|r| r.v_policy));
                    let name = preset.name();
                    series.push(Band::from_runs(
                        format!("{name}: estimated V(S0)"),
                        x.clone(),
                        &root,
                    ));
                    series.push(Band::from_runs(
                        format!("{name}: true value of the policy"),
                        x.clone(),
                        &policy,
                    ));
                    for (run, (r, p)) in root.iter().zip(&policy).enumerate() {
                        for (i, (vr, vp)) in r.iter().zip(p).enumerate() {
                            rows.push(vec![
                                name.to_string(),
                                xs[i].to_string(),
                                run.to_string(),
                                vr.to_string(),
                                vp.to_string(),
                            ]);
                        }
                    }
                }
                let study = search(settings, env, Preset::Study, vary, xs[0]).resolve(env)?;
                let (fixed, option) = if vary == "budget" {
                    (format!("depth={}", study.depth), String::new())
                } else {
                    (
                        format!("budget={}", study.budget),
                        format!(" --budget {}", study.budget),
                    )
                };
                let chart = BandChart {
                    title: format!("{env}: return from S0 vs MCTS {vary}"),
                    x_label: vary.to_string(),
                    y_label: "return from S0".into(),
                    log_x: vary == "budget",
                    series,
                };
                let stem = format!("mcts-{env}-{vary}");
                let csv = output::csv_bytes(&["preset", vary, "run", "v_root", "v_policy"], &rows)?;
                let caption = format!(
                    "{env}: return vs MCTS {vary}, mean of {n} runs with the min–max range shaded. Study parameters: UCT c={}, \
                     γ={}, {fixed}; best: the README's settings. Seed {}; reproduce one curve with \
                     `tinyrl sweep --env {env} --vary {vary} --values {} --runs {n} --preset study{option} --seed {}`.",
                    study.c,
                    study.gamma,
                    settings.seed,
                    xs.iter().map(u32::to_string).collect::<Vec<_>>().join(","),
                    settings.seed
                );
                report.figure(
                    &stem,
                    &band_chart_svg(&chart)?,
                    &caption,
                    &[(format!("{stem}.csv"), csv)],
                )?;
            }
        }
        Ok(())
    }
}

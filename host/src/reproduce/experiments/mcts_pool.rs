//! What a search reaches per kilobyte: MCTS quality against the node pool's size, for the
//! study and best presets, with a full pool kept as it is or recycled. On the grids the
//! quality is the exact start value of the policy found from every state; on Acrobot the mean
//! episode return with its 95 % interval.

use super::Experiment;
use super::mcts_sweeps::{budget_flag, preset_search};
use crate::dispatch::AnyEnv;
use crate::output;
use crate::planning::{Plan, PoolUse, Preset, WhenFullArg, episode, find_policy};
use crate::plot::{Band, BandChart, band_chart_svg};
use crate::reproduce::{Report, Results, Settings, result};
use crate::stats::mean_interval;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::fmt;
use std::str::FromStr;
use tinyrl::env::{AcrobotState, Cell, EnvId};
use tinyrl::mcts::Node;
use tinyrl::model::TabularModel;

pub(crate) struct MctsPool;

const ENVS: [EnvId; 4] = [
    EnvId::Gridworld,
    EnvId::CatMonsters,
    EnvId::CliffWalking,
    EnvId::Acrobot,
];
const MODES: [WhenFullArg; 2] = [WhenFullArg::Keep, WhenFullArg::Recycle];

/// Pool sizes; `None` is a pool that never fills ([`plan`] says which).
fn pools(settings: &Settings) -> Vec<Option<u32>> {
    let sizes: &[u32] = if settings.quick {
        &[1, 16, 256]
    } else {
        &[1, 4, 16, 64, 256, 1024, 4096]
    };
    sizes.iter().map(|&p| Some(p)).chain([None]).collect()
}

/// Presets drawn for `env`. Acrobot's study preset is left out: every one of its episodes is
/// truncated at −500 whatever the pool (see the README), and 100 episodes of it per point
/// would take hours.
fn presets(env: EnvId) -> &'static [Preset] {
    match AnyEnv::of(env) {
        AnyEnv::Grid(_) => &[Preset::Study, Preset::Best],
        AnyEnv::Acrobot(_) => &[Preset::Best],
    }
}

/// Whether a point of `env` is a mean over sampled episodes (Acrobot, in chunks of `CHUNK`)
/// rather than one exact value (the grids).
fn sampled(env: EnvId) -> bool {
    match AnyEnv::of(env) {
        AnyEnv::Grid(_) => false,
        AnyEnv::Acrobot(_) => true,
    }
}

/// Acrobot episodes per point (each a unit of `CHUNK` episodes).
fn episodes(settings: &Settings) -> usize {
    if settings.quick { 10 } else { 100 }
}
const CHUNK: usize = 10;

/// The pool size at index `p` of [`pools`], as unit `key` names it.
fn pool_size(settings: &Settings, key: &str, p: usize) -> anyhow::Result<Option<u32>> {
    pools(settings)
        .get(p)
        .copied()
        .ok_or_else(|| anyhow::anyhow!("'{key}': no pool size {p} in these settings"))
}

/// Acrobot's pool that never fills: a reused tree holds at most about 1600 nodes in a
/// 500-step episode (29 MB). Acrobot's default pool, the best preset's 512 nodes, does fill.
const ACROBOT_NEVER_FULL: u32 = 262_144;

/// The plan of one point. A pool of `None` never fills: the default pool on the grids (one
/// node per iteration, or per state with transpositions), [`ACROBOT_NEVER_FULL`] on Acrobot.
fn plan(
    settings: &Settings,
    env: EnvId,
    preset: Preset,
    mode: WhenFullArg,
    pool: Option<u32>,
) -> anyhow::Result<Plan> {
    let mut search = preset_search(settings, env, preset);
    search.pool = match AnyEnv::of(env) {
        AnyEnv::Grid(_) => pool,
        AnyEnv::Acrobot(_) => Some(pool.unwrap_or(ACROBOT_NEVER_FULL)),
    };
    search.when_full = Some(mode);
    search.resolve(env)
}

/// Bytes of one node of `env`'s pool.
fn node_bytes(env: EnvId) -> usize {
    match AnyEnv::of(env) {
        AnyEnv::Grid(_) => size_of::<Node<Cell>>(),
        AnyEnv::Acrobot(_) => size_of::<Node<AcrobotState>>(),
    }
}

/// One grid point as the journal records it: the pool's size, the exact start value of the
/// policy found, how the pools were used.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridRecord {
    pool: u32,
    value: f64,
    #[serde(rename = "use")]
    used: PoolUse,
}

/// One chunk of an Acrobot point: the pool's size, `CHUNK` episode returns, the pools' use.
#[derive(Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct AcrobotRecord {
    pool: u32,
    returns: Vec<f64>,
    #[serde(rename = "use")]
    used: PoolUse,
}

/// The key of one unit: `ENV/PRESET/MODE/pP/chunk-C`, with `P` the index of the pool size in
/// [`pools`] and `C` the chunk of episodes (always 0 on the grids).
#[derive(Clone, Copy, Debug, PartialEq)]
struct PoolKey {
    env: EnvId,
    preset: Preset,
    mode: WhenFullArg,
    pool: usize,
    chunk: usize,
}

/// The name of `mode` in keys.
fn mode_name(mode: WhenFullArg) -> &'static str {
    match mode {
        WhenFullArg::Keep => "keep",
        WhenFullArg::Recycle => "recycle",
    }
}

impl fmt::Display for PoolKey {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let k = self;
        let (preset, mode) = (k.preset.name(), mode_name(k.mode));
        write!(f, "{}/{preset}/{mode}/p{}/chunk-{}", k.env, k.pool, k.chunk)
    }
}

impl FromStr for PoolKey {
    type Err = anyhow::Error;

    fn from_str(key: &str) -> anyhow::Result<PoolKey> {
        let [env, preset, mode, pool, chunk] = super::words(key, "ENV/PRESET/MODE/pP/chunk-C")?;
        Ok(PoolKey {
            env: super::env_word(env)?,
            preset: Preset::from_name(preset)?,
            mode: MODES
                .into_iter()
                .find(|&m| mode_name(m) == mode)
                .ok_or_else(|| {
                    anyhow::anyhow!("unknown mode '{mode}' in '{key}': keep or recycle")
                })?,
            pool: super::number_word(pool, "p")?,
            chunk: super::number_word(chunk, "chunk-")?,
        })
    }
}

impl Experiment for MctsPool {
    fn name(&self) -> &'static str {
        "mcts-pool"
    }

    fn units(&self, settings: &Settings) -> Vec<String> {
        let mut keys = Vec::new();
        for env in ENVS {
            let chunks = if sampled(env) {
                episodes(settings) / CHUNK
            } else {
                1
            };
            for &preset in presets(env) {
                for mode in MODES {
                    for pool in 0..pools(settings).len() {
                        for chunk in 0..chunks {
                            let key = PoolKey {
                                env,
                                preset,
                                mode,
                                pool,
                                chunk,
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
        let PoolKey {
            env,
            preset,
            mode,
            pool,
            chunk,
        } = key.parse()?;
        let plan = plan(settings, env, preset, mode, pool_size(settings, key, pool)?)?;
        match AnyEnv::of(env) {
            AnyEnv::Grid(world) => {
                let found = find_policy(world, &plan, settings.seed, false)?;
                Ok(serde_json::to_value(GridRecord {
                    pool: plan.pool,
                    value: found.values[world.start_index()],
                    used: found.pool,
                })?)
            }
            AnyEnv::Acrobot(acrobot) => {
                // Episodes chunk·CHUNK.. of the point, on streams (seed, episode).
                let mut returns = Vec::new();
                let mut used = PoolUse::default();
                for i in chunk * CHUNK..(chunk + 1) * CHUNK {
                    let o = episode(&acrobot, &plan, i as u64)?;
                    returns.push(o.total);
                    used = used.and(o.pool);
                }
                Ok(serde_json::to_value(AcrobotRecord {
                    pool: plan.pool,
                    returns,
                    used,
                })?)
            }
        }
    }

    fn check(&self, settings: &Settings, key: &str, value: &Value) -> anyhow::Result<()> {
        let PoolKey {
            env,
            preset,
            mode,
            pool,
            ..
        } = key.parse()?;
        let recorded = match AnyEnv::of(env) {
            AnyEnv::Grid(_) => GridRecord::deserialize(value)?.pool,
            AnyEnv::Acrobot(_) => {
                let record = AcrobotRecord::deserialize(value)?;
                anyhow::ensure!(
                    record.returns.len() == CHUNK,
                    "{} returns recorded, not {CHUNK}",
                    record.returns.len()
                );
                record.pool
            }
        };
        let expected = plan(settings, env, preset, mode, pool_size(settings, key, pool)?)?.pool;
        anyhow::ensure!(
            recorded == expected,
            "a pool of {recorded} nodes recorded, not {expected}"
        );
        Ok(())
    }

    fn render(
        &self,
        settings: &Settings,
        results: &Results,
        report: &mut Report,
    ) -> anyhow::Result<()> {
        report.section("MCTS: quality per kilobyte of node pool");
        report.text(
            "The same searches with node pools from 1 node to one that never fills, the full pool kept as it is \
             (`--when-full keep`: the frontier keeps counting) or recycled (`--when-full recycle`: the least recently \
             visited leaf gives its slot). Grids: the exact start value of the policy found by MCTS from every state. \
             Acrobot: mean episode return with its 95 % interval (normal approximation).",
        );
        let sizes = pools(settings);
        let largest = sizes.iter().flatten().copied().max().unwrap_or(1);
        for env in ENVS {
            let bytes = node_bytes(env);
            let mut series = Vec::new();
            let mut rows = Vec::new();
            for &preset in presets(env) {
                for mode in MODES {
                    let (mut x, mut mean, mut lo, mut hi) =
                        (Vec::new(), Vec::new(), Vec::new(), Vec::new());
                    for (p, size) in sizes.iter().enumerate() {
                        let chunks = if sampled(env) {
                            episodes(settings) / CHUNK
                        } else {
                            1
                        };
                        // Every result was checked against its record type when the journal
                        // was read.
                        let units: Vec<&Value> = (0..chunks)
                            .filter_map(|chunk| {
                                let key = PoolKey {
                                    env,
                                    preset,
                                    mode,
                                    pool: p,
                                    chunk,
                                };
                                result(results, self.name(), &key.to_string())
                            })
                            .collect();
                        if units.is_empty() {
                            continue;
                        }
                        let (pool, use_all, (m, l, h)) = if sampled(env) {
                            let records = units
                                .iter()
                                .map(|u| AcrobotRecord::deserialize(*u))
                                .collect::<Result<Vec<_>, _>>()?;
                            let r: Vec<f64> =
                                records.iter().flat_map(|c| c.returns.clone()).collect();
                            let (m, half) = mean_interval(&r).unwrap_or((f64::NAN, f64::NAN));
                            let used = records
                                .iter()
                                .fold(PoolUse::default(), |a, b| a.and(b.used));
                            (records[0].pool, used, (m, m - half, m + half))
                        } else {
                            let record = GridRecord::deserialize(units[0])?;
                            let v = record.value;
                            (record.pool, record.used, (v, v, v))
                        };
                        let pool = f64::from(pool);
                        // The grids' default pool is drawn right of the largest explicit one.
                        x.push(match (size, sampled(env)) {
                            (Some(_), _) | (None, true) => pool,
                            (None, false) => 4.0 * f64::from(largest),
                        });
                        mean.push(m);
                        lo.push(l);
                        hi.push(h);
                        rows.push(vec![
                            preset.name().to_string(),
                            mode_name(mode).to_string(),
                            match (size, sampled(env)) {
                                (Some(_), _) => pool.to_string(),
                                (None, true) => format!("{pool} (never full)"),
                                (None, false) => format!("{pool} (default)"),
                            },
                            format!("{:.1}", pool * bytes as f64 / 1024.0),
                            m.to_string(),
                            l.to_string(),
                            h.to_string(),
                            use_all.pool_limited.to_string(),
                            use_all.nodes_used.to_string(),
                            use_all.recycled.to_string(),
                        ]);
                    }
                    series.push(Band {
                        label: format!("{}, {}", preset.name(), mode_name(mode)),
                        x,
                        mean,
                        min: lo,
                        max: hi,
                    });
                }
            }
            let stem = format!("mcts-{env}-pool");
            let csv = output::csv_bytes(
                &[
                    "preset",
                    "when_full",
                    "pool_nodes",
                    "pool_kb",
                    "value",
                    "low",
                    "high",
                    "pool_limited",
                    "nodes_used",
                    "recycled",
                ],
                &rows,
            )?;
            let chart = BandChart {
                title: format!("{env}: MCTS quality vs node pool"),
                x_label: format!(
                    "pool size in nodes ({bytes} B a node: 64 nodes = {:.1} KB, 1024 = {:.0} KB)",
                    64.0 * bytes as f64 / 1024.0,
                    1024.0 * bytes as f64 / 1024.0
                ),
                y_label: if sampled(env) {
                    "mean episode return (95 % interval)".into()
                } else {
                    "exact value at the start of the policy found".into()
                },
                log_x: true,
                series,
            };
            let what = if sampled(env) {
                format!(
                    "mean return of {} episodes per point with its 95 % interval shaded",
                    episodes(settings)
                )
            } else {
                "exact start value of the policy found by MCTS from every state".to_string()
            };
            let never_full = if sampled(env) {
                format!(" is a pool of {ACROBOT_NEVER_FULL} nodes, which never fills")
            } else {
                format!(
                    ", drawn at {}, is the default pool, which never fills (its size is in the data)",
                    4 * largest
                )
            };
            // 64 nodes (the small-pool goal's), or the largest pool below in a quick report.
            let example = sizes
                .iter()
                .flatten()
                .filter(|&&p| p <= 64)
                .max()
                .unwrap_or(&1);
            let caption = format!(
                "{env}: {what}, against the node pool ({bytes} bytes a node); the rightmost point of each curve{never_full}. \
                 Seed {}; one point: `tinyrl {} --env {env} --preset best --pool {example} --when-full recycle{}{}`.",
                settings.seed,
                if sampled(env) { "mcts" } else { "policy" },
                budget_flag(settings, env),
                if sampled(env) {
                    format!(" --episodes {}", episodes(settings))
                } else {
                    String::new()
                },
            );
            report.figure(
                &stem,
                &band_chart_svg(&chart)?,
                &caption,
                &[(format!("{stem}.csv"), csv)],
            )?;
        }
        Ok(())
    }
}

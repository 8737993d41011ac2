//! What `tinyrl train` prints and writes for people: the text report, the CSV of every
//! episode and the SVG figures (the JSON summary is in `summary`).

use super::engine::RunOutcome;
use super::engine::{GridJudgement, Reference, TrainOutcome};
use super::{Algo, BUFFER, CURVE_POINTS};
use crate::commands::solve::Solution;
use crate::plot::{Band, BandChart, PolicyPanel};
use crate::stats::median;
use crate::{grid_view, output, plot};
use std::io::Write;
use std::path::{Path, PathBuf};
use tinyrl::actor_critic::TRACE_CAPACITY;
use tinyrl::env::GridWorld;
use tinyrl::model::ActionSet;
use tinyrl::policy::EpisodeStats;

impl TrainOutcome {
    /// The run whose greedy start value is the median (the upper one for an even count).
    fn median_run(&self) -> Option<(usize, &GridJudgement)> {
        let mut runs: Vec<(usize, &GridJudgement)> = self.grid_runs().enumerate().collect();
        runs.sort_by(|a, b| {
            let key = |g: &GridJudgement| g.v_greedy_start.unwrap_or(f64::NEG_INFINITY);
            key(a.1).total_cmp(&key(b.1))
        });
        runs.get(runs.len() / 2).copied()
    }
}

/// Formats an exact value, or says it did not converge.
fn value_text(v: Option<f64>) -> String {
    v.map_or_else(|| "diverges".into(), |v| format!("{v:.4}"))
}

impl TrainOutcome {
    /// The report for people: settings, per-run figures and medians; for the grids the
    /// median run's greedy policy beside value iteration's.
    pub(crate) fn write_text(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        let s = &self.settings;
        writeln!(
            out,
            "{}: {}, {} runs × {} episodes, seed {}",
            s.env,
            s.algo.name(),
            self.runs.len(),
            s.episodes,
            s.seed
        )?;
        writeln!(out, "{}", s.describe())?;
        writeln!(out)?;
        match &self.reference {
            Reference::Grid(world, solution) => self.write_grid(world, solution, out)?,
            Reference::Acrobot => self.write_acrobot(out)?,
        }
        let overflow: u64 = self.runs.iter().map(RunOutcome::overflow).sum();
        if overflow > 0 {
            let what = match s.algo {
                Algo::Reinforce => {
                    format!("the {BUFFER}-step episode buffer cut {overflow} episode(s) short")
                }
                _ => format!("{overflow} trace entries were evicted (capacity {TRACE_CAPACITY})"),
            };
            writeln!(out, "note: {what}")?;
        }
        Ok(())
    }

    fn write_grid(
        &self,
        world: &GridWorld,
        reference: &Solution,
        out: &mut dyn Write,
    ) -> anyhow::Result<()> {
        if let Some((index, median)) = self.median_run() {
            let learned = grid_view::arrow_grid(world, |i| action_set(median.greedy[i]));
            let optimal = grid_view::arrow_grid(world, |i| reference.optimal[i]);
            let title = format!("greedy policy, run {} (median)", self.runs[index].run);
            writeln!(
                out,
                "{}",
                grid_view::side_by_side(&[
                    ("value iteration (ties shown)", &optimal),
                    (&title, &learned)
                ])
            )?;
            writeln!(out)?;
        }
        writeln!(
            out,
            "run   V_greedy(start)   V_stochastic(start)   optimal actions   greedy ends from"
        )?;
        for (r, g) in self.runs.iter().zip(self.grid_runs()) {
            writeln!(
                out,
                "{:>3}   {:>15}   {:>19}   {:>15}   {:>16}",
                r.run,
                value_text(g.v_greedy_start),
                value_text(g.v_stochastic_start),
                format!("{}/{}", g.optimal, g.states),
                if g.ends_everywhere {
                    "every state"
                } else {
                    "not everywhere"
                }
            )?;
        }
        let greedy = median(self.grid_runs().map(|g| g.v_greedy_start));
        let stochastic = median(self.grid_runs().map(|g| g.v_stochastic_start));
        let optimal = median(self.grid_runs().map(|g| Some(g.optimal as f64)));
        let ending = self.grid_runs().filter(|g| g.ends_everywhere).count();
        writeln!(
            out,
            "med   {:>15}   {:>19}   {:>15}   {:>16}",
            value_text(greedy),
            value_text(stochastic),
            optimal.map_or_else(String::new, |o| o.to_string()),
            format!("{ending} of {} runs", self.runs.len())
        )?;
        if let Some(v_star) = self.v_star_start() {
            writeln!(out)?;
            writeln!(
                out,
                "V*(start) = {v_star:.4} (value iteration, γ {})",
                self.settings.common.gamma
            )?;
            for (name, v) in [("greedy", greedy), ("stochastic", stochastic)] {
                if let Some(v) = v {
                    // A ratio reads backwards for negative values: say how far below V* instead.
                    let gap = if v_star > 0.0 {
                        format!("{:.1}% of V*", 100.0 * v / v_star)
                    } else {
                        format!("V* {:+.4}", v - v_star)
                    };
                    writeln!(out, "median V_{name}(start) = {v:.4} ({gap})")?;
                }
            }
        }
        Ok(())
    }

    fn write_acrobot(&self, out: &mut dyn Write) -> anyhow::Result<()> {
        writeln!(
            out,
            "mean return over {} evaluation episodes per run and policy",
            self.settings.eval
        )?;
        writeln!(out, "run   stochastic     greedy")?;
        for (r, a) in self.runs.iter().zip(self.acrobot_runs()) {
            writeln!(
                out,
                "{:>3}   {:>10.2} {:>10.2}",
                r.run, a.stochastic, a.greedy
            )?;
        }
        let stochastic = median(self.acrobot_runs().map(|a| Some(a.stochastic)));
        let greedy = median(self.acrobot_runs().map(|a| Some(a.greedy)));
        writeln!(
            out,
            "med   {:>10.2} {:>10.2}",
            stochastic.unwrap_or(f64::NAN),
            greedy.unwrap_or(f64::NAN)
        )?;
        Ok(())
    }

    /// `episodes.csv`: one row per run and episode (from 1).
    pub(crate) fn csv(&self) -> anyhow::Result<Vec<u8>> {
        let rows = self.runs.iter().flat_map(|r| {
            r.episodes.iter().enumerate().map(move |(i, e)| {
                [
                    r.run.to_string(),
                    (i + 1).to_string(),
                    e.total_reward.to_string(),
                    e.length.to_string(),
                    e.policy_loss.to_string(),
                    e.value_loss.to_string(),
                ]
            })
        });
        output::csv_bytes(
            &[
                "run",
                "episode",
                "return",
                "length",
                "policy_loss",
                "value_loss",
            ],
            rows,
        )
    }

    /// A learning curve over episodes: mean over runs with the min–max range shaded, each
    /// point the mean of a window of episodes when there are more than [`CURVE_POINTS`].
    pub(crate) fn curve(&self, what: &str, value: impl Fn(&EpisodeStats) -> f64) -> BandChart {
        let s = &self.settings;
        let episodes = s.episodes as usize;
        let window = episodes.div_ceil(CURVE_POINTS).max(1);
        let x = (0..episodes)
            .step_by(window)
            .map(|start| (start + 1 + (start + window).min(episodes)) as f64 / 2.0)
            .collect();
        let runs: Vec<Vec<f64>> = self
            .runs
            .iter()
            .map(|r| {
                r.episodes
                    .chunks(window)
                    .map(|c| c.iter().map(&value).sum::<f64>() / c.len() as f64)
                    .collect()
            })
            .collect();
        let x_label = if window > 1 {
            format!("episode (each point: the mean of {window} episodes)")
        } else {
            "episode".into()
        };
        BandChart {
            title: format!("{} · {} — {what}", s.env, s.algo.name()),
            x_label,
            y_label: what.into(),
            log_x: false,
            series: vec![Band::from_runs(
                format!("mean of {} runs, min–max shaded", self.runs.len()),
                x,
                &runs,
            )],
        }
    }

    /// Writes episodes.csv, summary.json, return.svg, policy_loss.svg, value_loss.svg and
    /// (grids) policy.svg into `dir`; returns the paths written.
    pub(crate) fn write_files(&self, dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
        let mut written = Vec::new();
        let mut put = |name: &str, bytes: &[u8]| -> anyhow::Result<()> {
            let path = dir.join(name);
            output::write_atomic(&path, bytes)?;
            written.push(path);
            Ok(())
        };
        put("episodes.csv", &self.csv()?)?;
        let mut summary = serde_json::to_vec_pretty(&self.summary())?;
        summary.push(b'\n');
        put("summary.json", &summary)?;
        let charts = [
            ("return.svg", self.curve("return", |e| e.total_reward)),
            (
                "policy_loss.svg",
                self.curve("mean policy loss", |e| e.policy_loss),
            ),
            (
                "value_loss.svg",
                self.curve("mean value loss", |e| e.value_loss),
            ),
        ];
        for (name, chart) in &charts {
            put(name, plot::band_chart_svg(chart)?.as_bytes())?;
        }
        if let (Reference::Grid(world, reference), Some((index, median))) =
            (&self.reference, self.median_run())
        {
            let panels = [
                PolicyPanel {
                    title: "value iteration (ties shown)".into(),
                    world,
                    actions: reference.optimal.clone(),
                    flagged: vec![false; median.greedy.len()],
                },
                PolicyPanel::judged(
                    format!("greedy, run {} (median)", self.runs[index].run),
                    world,
                    |s| median.greedy[s],
                    &reference.optimal,
                ),
            ];
            let caption = format!(
                "{} · {}: learned greedy policy vs value iteration (γ {}); non-optimal states shaded",
                self.settings.env,
                self.settings.algo.name(),
                self.settings.common.gamma
            );
            put("policy.svg", plot::policy_svg(&caption, &panels).as_bytes())?;
        }
        Ok(written)
    }
}

fn action_set(action: Option<usize>) -> ActionSet {
    ActionSet(action.map_or(0, |a| 1 << a))
}

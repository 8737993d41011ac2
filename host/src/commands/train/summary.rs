//! The JSON summary of `tinyrl train`: typed records of the settings, every run and the
//! medians over runs.

use super::engine::{Judgement, Reference, TrainOutcome};
use super::settings::SettingsRecord;
use crate::grid_view;
use crate::stats::median;
use serde::Serialize;
use tinyrl::env::Action;

/// The JSON summary of `tinyrl train`: env, algo, settings, V*(start) (grids), one entry per
/// run, and the medians of the per-run figures.
#[derive(Debug, Serialize)]
pub(crate) struct Summary {
    env: &'static str,
    algo: &'static str,
    settings: SettingsRecord,
    #[serde(flatten)]
    reference: Option<GridReference>,
    runs: Vec<RunSummary>,
    pub(crate) medians: Medians,
}

/// What the grid runs are judged against.
#[derive(Debug, Serialize)]
struct GridReference {
    v_star_start: Option<f64>,
    runs_greedy_ends_everywhere: usize,
}

/// One run in the summary.
#[derive(Debug, Serialize)]
struct RunSummary {
    run: u32,
    seed: u64,
    #[serde(flatten)]
    judged: Option<Judged>,
    overflow: u64,
}

/// How one run's final policy does.
#[derive(Debug, Serialize)]
#[serde(untagged)]
enum Judged {
    Grid {
        policy: Vec<Vec<Option<&'static str>>>,
        v_greedy_start: Option<f64>,
        v_stochastic_start: Option<f64>,
        optimal_actions: usize,
        states: usize,
        greedy_ends_everywhere: bool,
    },
    Acrobot {
        eval_mean_return_stochastic: f64,
        eval_mean_return_greedy: f64,
    },
}

/// The medians over runs of the per-run figures.
#[derive(Debug, Serialize)]
#[serde(untagged)]
pub(crate) enum Medians {
    /// Exact start values of the greedy and the stochastic policy, and states where the greedy
    /// action is optimal.
    Grid {
        v_greedy_start: Option<f64>,
        v_stochastic_start: Option<f64>,
        optimal_actions: Option<f64>,
    },
    /// Mean evaluation returns of the stochastic and the greedy policy.
    Acrobot {
        eval_mean_return_stochastic: Option<f64>,
        eval_mean_return_greedy: Option<f64>,
    },
}

impl TrainOutcome {
    /// The JSON summary: env, algo, settings, V*(start) (grids), one entry per run, and the
    /// medians of the per-run figures.
    pub(crate) fn summary(&self) -> Summary {
        let s = &self.settings;
        let runs = self
            .runs
            .iter()
            .map(|r| RunSummary {
                run: r.run,
                seed: s.seed,
                judged: match (&r.judgement, &self.reference) {
                    (Judgement::Grid(g), Reference::Grid(world, _)) => {
                        let name = |i: usize| Action::from_index(i).map(Action::name);
                        Some(Judged::Grid {
                            policy: grid_view::json_rows(world, |i| g.greedy[i].and_then(name)),
                            v_greedy_start: g.v_greedy_start,
                            v_stochastic_start: g.v_stochastic_start,
                            optimal_actions: g.optimal,
                            states: g.states,
                            greedy_ends_everywhere: g.ends_everywhere,
                        })
                    }
                    (Judgement::Acrobot(a), _) => Some(Judged::Acrobot {
                        eval_mean_return_stochastic: a.stochastic,
                        eval_mean_return_greedy: a.greedy,
                    }),
                    (Judgement::Grid(_), Reference::Acrobot) => None,
                },
                overflow: r.overflow(),
            })
            .collect();
        let (reference, medians) = if let Reference::Grid(..) = self.reference {
            let grid = || self.grid_runs();
            let reference = GridReference {
                v_star_start: self.v_star_start(),
                runs_greedy_ends_everywhere: grid().filter(|g| g.ends_everywhere).count(),
            };
            let medians = Medians::Grid {
                v_greedy_start: median(grid().map(|g| g.v_greedy_start)),
                v_stochastic_start: median(grid().map(|g| g.v_stochastic_start)),
                optimal_actions: median(grid().map(|g| Some(g.optimal as f64))),
            };
            (Some(reference), medians)
        } else {
            let acro = || self.acrobot_runs();
            let medians = Medians::Acrobot {
                eval_mean_return_stochastic: median(acro().map(|a| Some(a.stochastic))),
                eval_mean_return_greedy: median(acro().map(|a| Some(a.greedy))),
            };
            (None, medians)
        };
        Summary {
            env: s.env.name(),
            algo: s.algo.name(),
            settings: s.record(self.runs.len()),
            reference,
            runs,
            medians,
        }
    }
}

//! `tinyrl reproduce`: every figure and table of the study, and the comparisons it lacks, in
//! one offline HTML report.
//!
//! The work is split into *units* (one run of one setting of one experiment), each a pure
//! function of the run's settings and its key. Units run in parallel and each is recorded in
//! the [`journal`] as it finishes, so that:
//! - results do not depend on `--jobs` (every unit draws from its own random stream);
//! - an interrupted run continues with `--resume` and loses only the units in flight;
//! - `--shard K/N` computes every N-th unit, and a run without `--shard` over the gathered
//!   journals renders the report without recomputing.

mod experiments;
mod journal;
mod report;

pub(crate) use experiments::Experiment;
pub(crate) use report::Report;

use crate::args::usage;
use crate::runs;
use journal::Journal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::io::{IsTerminal, Write};
use std::path::PathBuf;
use std::sync::atomic::{AtomicUsize, Ordering};

/// What every unit may depend on. Recorded in the journal, so results computed with other
/// settings are never mixed in.
#[derive(Clone, Debug)]
pub(crate) struct Settings {
    /// Small budgets and few episodes: the same report as a smoke test.
    pub(crate) quick: bool,
    /// Base seed; every unit derives its own stream from it.
    pub(crate) seed: u64,
}

/// The journal's `settings.json`: the [`Settings`] and the version that computed with them.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SettingsRecord {
    quick: bool,
    seed: u64,
    version: String,
}

impl Settings {
    fn record(&self) -> SettingsRecord {
        SettingsRecord {
            quick: self.quick,
            seed: self.seed,
            version: env!("CARGO_PKG_VERSION").to_string(),
        }
    }

    /// "quick" or "full", for captions.
    pub(crate) fn mode(&self) -> &'static str {
        if self.quick { "quick" } else { "full" }
    }
}

/// Results of finished units, by full key (`experiment/unit`).
pub(crate) type Results = BTreeMap<String, Value>;

/// The result of `experiment`'s unit `key`, if it finished.
pub(crate) fn result<'r>(results: &'r Results, experiment: &str, key: &str) -> Option<&'r Value> {
    results.get(&format!("{experiment}/{key}"))
}

/// `--shard K/N`: this machine runs units K, K+N, K+2N, … (counting from 1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct Shard {
    pub(crate) index: usize,
    pub(crate) count: usize,
}

/// Parses `K/N` with 1 ≤ K ≤ N.
pub(crate) fn parse_shard(text: &str) -> Result<Shard, String> {
    let allowed = "give K/N with whole numbers 1 <= K <= N";
    let (k, n) = text
        .split_once('/')
        .ok_or_else(|| format!("'{text}' is not a shard: {allowed}"))?;
    match (k.trim().parse::<usize>(), n.trim().parse::<usize>()) {
        (Ok(index), Ok(count)) if index >= 1 && index <= count => Ok(Shard { index, count }),
        _ => Err(format!("'{text}' is not a shard: {allowed}")),
    }
}

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// Directory for the report, its figures, data and journal.
    #[arg(long, value_name = "DIR", default_value = "report")]
    pub(crate) out: PathBuf,
    /// Small budgets and few episodes: the whole report in well under a minute.
    #[arg(long)]
    pub(crate) quick: bool,
    /// Worker threads; default: every core. Results do not depend on it.
    #[arg(long, value_name = "N", value_parser = crate::args::count)]
    pub(crate) jobs: Option<u32>,
    /// Continue an interrupted run in DIR, reusing the units its journal records.
    #[arg(long)]
    pub(crate) resume: bool,
    /// Compute only every N-th unit, starting with the K-th (for job arrays); gather the
    /// journals into one DIR and run again without --shard to render.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub(crate) shard: Option<Shard>,
    /// Base seed; 0, as for every other command, so each figure matches the command line its
    /// caption gives.
    #[arg(long, value_name = "S", default_value_t = 0, value_parser = crate::args::seed)]
    pub(crate) seed: u64,
}

struct Unit<'e> {
    experiment: &'e dyn Experiment,
    key: String,
}

pub(crate) fn run(args: &Args, out: &mut dyn Write) -> anyhow::Result<()> {
    let settings = Settings {
        quick: args.quick,
        seed: args.seed,
    };
    let experiments = experiments::all();
    let plan: Vec<Unit<'_>> = experiments
        .iter()
        .flat_map(|e| {
            e.units(&settings).into_iter().map(move |k| Unit {
                experiment: e.as_ref(),
                key: format!("{}/{k}", e.name()),
            })
        })
        .collect();
    crate::output::check_dir("--out", &args.out)?;
    let journal = Journal::at(&args.out);
    if let Some(recorded) = journal.settings()?
        && recorded != settings.record()
    {
        usage!(
            "{} holds results computed with other settings ({}): choose another --out or remove it",
            args.out.display(),
            serde_json::to_string(&recorded)?
        );
    }
    let finished = checked(&settings, &journal, &plan);
    let mine: Vec<&Unit<'_>> = plan
        .iter()
        .enumerate()
        .filter(|(i, _)| args.shard.is_none_or(|s| i % s.count == s.index - 1))
        .map(|(_, u)| u)
        .collect();
    let todo: Vec<&Unit<'_>> = mine
        .iter()
        .copied()
        .filter(|u| !finished.contains_key(&u.key))
        .collect();
    let done_of_mine = mine.len() - todo.len();
    if done_of_mine > 0 && !todo.is_empty() && !args.resume {
        usage!(
            "{} already holds {done_of_mine} of these {} units: pass --resume to compute the remaining {}, or choose another --out",
            args.out.display(),
            mine.len(),
            todo.len()
        );
    }
    journal.record_settings(&settings.record())?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.map_or(0, |j| j as usize))
        .build()?;
    let started = std::time::Instant::now();
    pool.install(|| compute(&settings, &journal, &todo))?;
    let elapsed = started.elapsed().as_secs_f64();
    writeln!(
        out,
        "computed {} units in {elapsed:.1} s ({} were already in the journal)",
        todo.len(),
        done_of_mine
    )?;
    if let Some(shard) = args.shard {
        writeln!(
            out,
            "shard {}/{} done: gather every shard's {}/journal into one directory and run `tinyrl reproduce --out DIR` to render",
            shard.index,
            shard.count,
            args.out.display()
        )?;
        return Ok(());
    }
    let results = checked(&settings, &journal, &plan);
    let subtitle = format!(
        "tinyrl {} — {} run, seed {}; every unit of work is recorded in journal/",
        env!("CARGO_PKG_VERSION"),
        settings.mode(),
        settings.seed
    );
    let mut report = Report::new(
        &args.out,
        "tinyrl: the study reproduced, and beyond",
        &subtitle,
    );
    for experiment in &experiments {
        experiment.render(&settings, &results, &mut report)?;
    }
    let page = report.write()?;
    writeln!(out, "report: {}", page.display())?;
    Ok(())
}

/// The units of `plan` that the journal records with a result that passes its experiment's
/// [`Experiment::check`]. A result that does not (extra fields, missing ones, lengths that do
/// not match the settings) is reported with its file and left out: it is computed again and
/// never rendered.
fn checked(settings: &Settings, journal: &Journal, plan: &[Unit<'_>]) -> Results {
    let mut finished = journal.finished(plan.iter().map(|u| u.key.as_str()));
    for unit in plan {
        let Some(value) = finished.get(&unit.key) else {
            continue;
        };
        let key = unit.key.split_once('/').map_or("", |(_, k)| k);
        if let Err(e) = unit.experiment.check(settings, key, value) {
            eprintln!(
                "warning: {} is not a result of this unit ({e:#}): it is computed again",
                journal.file(&unit.key).display()
            );
            finished.remove(&unit.key);
        }
    }
    finished
}

/// Counts finished units for one progress bar, and logs every tenth when there is no terminal.
struct Progress {
    label: String,
    bar: indicatif::ProgressBar,
    total: usize,
    done: AtomicUsize,
}

impl Progress {
    fn new(bars: &indicatif::MultiProgress, label: &str, total: usize) -> Progress {
        let bar = bars.add(runs::progress_bar(total as u64, label));
        Progress {
            label: label.to_string(),
            bar,
            total,
            done: AtomicUsize::new(0),
        }
    }

    fn tick(&self, log: bool) {
        self.bar.inc(1);
        let n = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if log && n * 10 / self.total.max(1) != (n - 1) * 10 / self.total.max(1) {
            eprintln!("reproduce: {}: {n}/{} units done", self.label, self.total);
        }
    }
}

/// Computes `todo` in parallel, recording each unit as it finishes, with a progress bar per
/// experiment and one overall on a terminal (plain log lines otherwise).
fn compute(settings: &Settings, journal: &Journal, todo: &[&Unit<'_>]) -> anyhow::Result<()> {
    let log = !std::io::stderr().is_terminal();
    let bars = indicatif::MultiProgress::new();
    let mut names: Vec<&str> = todo.iter().map(|u| u.experiment.name()).collect();
    names.dedup();
    let per_experiment: Vec<Progress> = names
        .iter()
        .map(|&name| {
            Progress::new(
                &bars,
                name,
                todo.iter().filter(|u| u.experiment.name() == name).count(),
            )
        })
        .collect();
    let overall = Progress::new(&bars, "all", todo.len());
    let result = todo.par_iter().try_for_each(|unit| -> anyhow::Result<()> {
        let value = unit
            .experiment
            .compute(settings, unit.key.split_once('/').map_or("", |(_, k)| k))
            .map_err(|e| anyhow::anyhow!("{}: {e:#}", unit.key))?;
        journal.record(&unit.key, &value)?;
        if let Some(progress) = per_experiment
            .iter()
            .find(|p| p.label == unit.experiment.name())
        {
            progress.tick(log);
        }
        overall.tick(false);
        Ok(())
    });
    for progress in per_experiment.iter().chain([&overall]) {
        progress.bar.finish_and_clear();
    }
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A journal file that does not parse as its unit's record is left out of the results.
    #[test]
    fn a_bad_record_in_the_journal_is_not_a_result() {
        let dir = std::env::temp_dir().join(format!("tinyrl-journal-{}", std::process::id()));
        let settings = Settings {
            quick: true,
            seed: 0,
        };
        let experiments = experiments::all();
        let plan: Vec<Unit<'_>> = experiments
            .iter()
            .map(|e| Unit {
                experiment: e.as_ref(),
                key: format!("{}/{}", e.name(), e.units(&settings)[0]),
            })
            .collect();
        let journal = Journal::at(&dir);
        let bogus: Value = serde_json::from_str(r#"{"return": [1.0], "bogus": 1}"#).unwrap();
        for unit in &plan {
            journal.record(&unit.key, &bogus).unwrap();
        }
        assert_eq!(
            journal.finished(plan.iter().map(|u| u.key.as_str())).len(),
            plan.len()
        );
        assert!(checked(&settings, &journal, &plan).is_empty());
        std::fs::remove_dir_all(dir).unwrap();
    }
}

//! `tinyrl play`: a trained Acrobot actor from a weights file (`tinyrl train --export`) acting
//! greedily for whole episodes, printing exactly the lines the `acrobot-controller` firmware
//! prints for the same file, so `embedded/run.sh` can compare them bit for bit.

use crate::args::{self, UsageError};
use crate::commands::train::Settings;
use crate::output;
use std::io::Write;
use std::path::{Path, PathBuf};
use tinyrl::env::{Acrobot, EnvId, Environment};
use tinyrl::policy::{Mode, SoftmaxPolicy, episode_return};
use tinyrl::weights::{ActorWeights, encode, encoded_len};

#[derive(Debug, clap::Args)]
pub(crate) struct Args {
    /// The actor, as written by `tinyrl train --env acrobot --export FILE`.
    #[arg(long, value_name = "FILE")]
    pub(crate) weights: PathBuf,
    /// Episodes to play; episode i starts from random stream (seed, i).
    #[arg(long, value_name = "N", default_value_t = 10, value_parser = args::count)]
    pub(crate) episodes: u32,
    /// Base seed of the episodes' streams.
    #[arg(long, value_name = "S", default_value_t = 0, value_parser = crate::args::seed)]
    pub(crate) seed: u64,
}

/// Checks that `settings` train an actor the weights format can hold (a tile-coded one), so
/// `--export` is refused before any training.
///
/// # Errors
///
/// A [`UsageError`] for a grid world.
pub(crate) fn check_export(settings: &Settings) -> Result<(), UsageError> {
    match (settings.env, settings.tiles) {
        (EnvId::Acrobot, Some(_)) => Ok(()),
        (env, _) => Err(UsageError(format!(
            "--export is not allowed with --env {env}: only acrobot's tile-coded actor is \
             exported (a grid policy is a table: see `tinyrl train --out`)"
        ))),
    }
}

/// Writes the actor `theta` trained under `settings` to `path` in the weights format, whole
/// or not at all.
///
/// # Errors
///
/// As [`check_export`]; an error of the core's encoder or of the file system.
pub(crate) fn export(settings: &Settings, theta: &[f32], path: &Path) -> anyhow::Result<()> {
    check_export(settings)?;
    let coder = settings
        .tiles
        .ok_or_else(|| UsageError("acrobot needs a tile coder".into()))?;
    let mut bytes = vec![0u8; encoded_len(theta.len())];
    encode(&coder, Acrobot::default().num_actions(), theta, &mut bytes)?;
    output::write_atomic(path, &bytes)
}

/// One line per episode: its return, as a whole number and as the bits of the `f64`.
pub(crate) fn run(args: &Args, out: &mut dyn Write) -> anyhow::Result<()> {
    let path = args.weights.display();
    let bytes = std::fs::read(&args.weights)
        .map_err(|e| UsageError(format!("cannot read weights file {path}: {e}")))?;
    let actor = ActorWeights::parse(&bytes)
        .map_err(|e| UsageError(format!("weights file {path} is refused: {e}")))?;
    let env = Acrobot::default();
    if actor.num_actions() != env.num_actions() {
        return Err(UsageError(format!(
            "weights file {path} has {} actions: acrobot has {}",
            actor.num_actions(),
            env.num_actions()
        ))
        .into());
    }
    let theta: Vec<f32> = actor.weights().collect();
    let policy = SoftmaxPolicy::new(&theta[..], actor.num_actions())?;
    for i in 0..args.episodes {
        let mut rng = tinyrl::rng::stream(args.seed, u64::from(i));
        let total = episode_return(&env, &actor.coder(), &policy, Mode::Greedy, &mut rng)?;
        writeln!(out, "{}", episode_line(i, total))?;
    }
    Ok(())
}

/// The line both this command and the firmware print for an episode.
pub(crate) fn episode_line(episode: u32, total: f64) -> String {
    format!(
        "episode {episode} return {} bits {:016x}",
        total as i32,
        total.to_bits()
    )
}

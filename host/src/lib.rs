//! The `tinyrl` command line as a library: [`run`] parses arguments, runs one command and
//! returns the process exit code, writing to the streams it is given so tests can run it
//! in-process.
//!
//! Exit codes: 0 success, 1 a failure while running (an unwritable file, say), 2 bad input —
//! always reported as one line that names the value and what is allowed (no command at all
//! gets the help, on stderr).

#![deny(missing_docs)]

mod args;
mod cli;
mod commands;
mod dispatch;
mod grid_view;
mod output;
pub mod planning;
mod plot;
mod reproduce;
mod runs;
mod stats;

use clap::error::ErrorKind;
use clap::{Arg, CommandFactory, FromArgMatches};
use std::ffi::OsString;
use std::io::Write;

/// Runs the command line `args` (including the program name) and returns the exit code.
pub fn run<I, T>(args: I, out: &mut dyn Write, err: &mut dyn Write) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let parsed = command()
        .try_get_matches_from(args)
        .and_then(|m| cli::Cli::from_arg_matches(&m));
    let cli = match parsed {
        Ok(cli) => cli,
        Err(e) if matches!(e.kind(), ErrorKind::DisplayHelp | ErrorKind::DisplayVersion) => {
            let _ = write!(out, "{e}");
            return 0;
        }
        // `tinyrl` alone: the list of commands is the useful answer, not its first line.
        Err(e) if e.kind() == ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand => {
            let _ = write!(err, "{e}");
            return 2;
        }
        Err(e) => {
            let _ = writeln!(err, "{}", one_line(&e.render().to_string()));
            return 2;
        }
    };
    match cli.command.run(out) {
        Ok(()) => 0,
        // A reader that stops early (`tinyrl … | head`) is not a failure.
        Err(e) if e.chain().any(is_broken_pipe) => 0,
        Err(e) => {
            let _ = writeln!(err, "error: {e:#}");
            if e.is::<args::UsageError>() { 2 } else { 1 }
        }
    }
}

/// The command tree, where every option that takes one value also takes one that starts with
/// `-`: `--episodes -1` then reaches the option's own check, whose message names the option
/// and what is allowed, instead of clap's "unexpected argument '-1'", which names neither.
fn command() -> clap::Command {
    fn hyphen_values(arg: Arg) -> Arg {
        if arg.get_action().takes_values() && arg.get_num_args().is_none() {
            arg.allow_hyphen_values(true)
        } else {
            arg
        }
    }
    cli::Cli::command().mut_subcommands(|c| c.mut_args(hyphen_values))
}

/// Clap's message up to its first blank line, folded into one line: the error and the values
/// it names, without the usage block.
fn one_line(message: &str) -> String {
    let head: Vec<&str> = message
        .lines()
        .take_while(|l| !l.trim().is_empty())
        .map(str::trim)
        .collect();
    head.join(" ")
}

/// Whether `e` is a write to a closed pipe, directly or inside a JSON or CSV writer's error.
fn is_broken_pipe(e: &(dyn std::error::Error + 'static)) -> bool {
    let kind = if let Some(e) = e.downcast_ref::<std::io::Error>() {
        Some(e.kind())
    } else if let Some(e) = e.downcast_ref::<serde_json::Error>() {
        e.io_error_kind()
    } else {
        None
    };
    kind == Some(std::io::ErrorKind::BrokenPipe)
}

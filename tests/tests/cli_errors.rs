//! Bad input as a new user types it: every case exits 2 with one line on stderr that names the
//! option and what is allowed, prints nothing on stdout, and (for numbers) tells a value out of
//! range apart from one that is not a number.

use tinyrl_tests::tinyrl;

/// Runs `args`, which must fail with exit 2 and one line naming each of `named`.
fn refused(args: &[&str], named: &[&str]) {
    let (code, out, err) = tinyrl(args);
    assert_eq!(code, 2, "{args:?}: {err}");
    assert!(out.is_empty(), "{args:?} printed {out}");
    assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
    for name in named {
        assert!(err.contains(name), "{args:?}: {err} does not name {name}");
    }
}

#[test]
fn negative_numbers_reach_the_option_and_are_out_of_range() {
    let train = ["train", "--algo", "reinforce", "--env", "gridworld"];
    refused(
        &[&train[..], &["--episodes", "-1"]].concat(),
        &["--episodes", "-1 is out of range", "from 1 to 4294967295"],
    );
    refused(
        &["mcts", "--env", "gridworld", "--budget", "-3"],
        &["--budget", "-3 is out of range"],
    );
    refused(
        &["mcts", "--env", "gridworld", "--seed", "-1"],
        &["--seed", "out of range", "18446744073709551615"],
    );
    refused(
        &[&train[..], &["--runs", "-2"]].concat(),
        &["--runs", "out of range"],
    );
    refused(
        &[&train[..], &["--gamma", "-0.5"]].concat(),
        &["--gamma", "-0.5", "(0, 1]"],
    );
    refused(
        &[
            "train",
            "--algo",
            "reinforce",
            "--env",
            "acrobot",
            "--tilings",
            "-2",
        ],
        &["--tilings", "out of range"],
    );
    refused(
        &[
            "sweep",
            "--env",
            "gridworld",
            "--vary",
            "budget",
            "--values",
            "-1,10",
        ],
        &["--values", "-1 is out of range"],
    );
}

#[test]
fn out_of_range_is_not_called_not_a_number() {
    refused(
        &["mcts", "--env", "gridworld", "--budget", "4294967296"],
        &[
            "--budget",
            "4294967296 is out of range",
            "from 1 to 4294967295",
        ],
    );
    refused(
        &["mcts", "--env", "gridworld", "--budget", "abc"],
        &["--budget", "'abc' is not a number"],
    );
    refused(
        &["mcts", "--env", "gridworld", "--episodes", "2.5"],
        &["--episodes", "2.5 is not a whole number"],
    );
    refused(
        &[
            "policy",
            "--env",
            "gridworld",
            "--seed",
            "99999999999999999999999",
        ],
        &["--seed", "out of range"],
    );
    // A missing value: the next option is taken as the value and refused by name.
    refused(
        &["mcts", "--env", "gridworld", "--budget", "--json"],
        &["--budget", "'--json' is not a number"],
    );
}

#[test]
fn an_unwritable_out_is_bad_input() {
    for args in [
        &["reproduce", "--quick", "--out", "/proc/x"][..],
        &[
            "sweep",
            "--env",
            "gridworld",
            "--vary",
            "budget",
            "--values",
            "10",
            "--out",
            "/proc/x",
        ],
        &[
            "train",
            "--algo",
            "reinforce",
            "--env",
            "gridworld",
            "--episodes",
            "1",
            "--out",
            "/proc/x",
        ],
        &[
            "train",
            "--algo",
            "reinforce",
            "--env",
            "acrobot",
            "--episodes",
            "1",
            "--export",
            "/proc/x/w.bin",
        ],
        &["policy", "--env", "gridworld", "--svg", "/proc/x/p.svg"],
    ] {
        refused(args, &["/proc/x", "cannot be written"]);
    }
}

/// A directory where a file is to go could only be found when the file is renamed into place,
/// after all the work: it is refused before any.
#[test]
fn a_directory_given_as_an_output_file_is_bad_input() {
    let dir = std::env::temp_dir().join(format!("tinyrl-cli-errors-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.to_str().unwrap();
    for args in [
        &[
            "train",
            "--algo",
            "reinforce",
            "--env",
            "acrobot",
            "--episodes",
            "1",
            "--export",
            path,
        ][..],
        &["policy", "--env", "gridworld", "--svg", path],
    ] {
        refused(args, &[path, "is a directory"]);
    }
    std::fs::remove_dir(dir).unwrap();
}

/// `--values` sets the swept option, so giving that option as well is refused, not ignored.
#[test]
fn a_sweep_refuses_the_option_it_varies() {
    for (vary, option) in [("budget", "--budget"), ("depth", "--depth")] {
        refused(
            &[
                "sweep",
                "--env",
                "gridworld",
                "--vary",
                vary,
                "--values",
                "10",
                option,
                "20",
            ],
            &[&format!("{option} 20 is not allowed with --vary {vary}")],
        );
    }
}

/// The same message for a terminal start on every environment, Acrobot's included.
#[test]
fn a_terminal_start_is_refused_alike_on_every_environment() {
    for (env, from) in [
        ("gridworld", "4,4"),
        ("cat-monsters", "4,4"),
        ("cliff-walking", "3,11"),
        ("cliff-walking-terminal", "3,5"),
        ("acrobot", "3.141592653589793,0.1,0,0"),
    ] {
        refused(
            &["rollout", "--env", env, "--from", from, "--actions", "0"],
            &[&format!("--from {from} is terminal: no step can follow it")],
        );
    }
    // A negative, non-terminal Acrobot start still parses.
    let (code, _, err) = tinyrl(&[
        "rollout",
        "--env",
        "acrobot",
        "--from",
        "-0.1,0,0,0",
        "--actions",
        "0",
    ]);
    assert_eq!(code, 0, "{err}");
}

/// `tinyrl` alone lists the commands (on stderr, exit 2), not just the program's first line.
#[test]
fn no_command_gets_the_list_of_commands() {
    let (code, out, err) = tinyrl(&[]);
    assert_eq!(code, 2, "{err}");
    assert!(out.is_empty(), "{out}");
    for command in ["Usage: tinyrl <COMMAND>", "envs", "train", "reproduce"] {
        assert!(err.contains(command), "{err} does not name {command}");
    }
}

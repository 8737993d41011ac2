//! The command line, run in-process: output shapes, values against the core's oracles, and
//! one-line errors with exit code 2 for bad input.

use tinyrl::env::{Acrobot, AcrobotState, Environment};
use tinyrl_tests::{json, tinyrl};

#[test]
fn envs_lists_every_environment_with_layouts() {
    let (code, out, _) = tinyrl(&["envs"]);
    assert_eq!(code, 0);
    for id in [
        "gridworld",
        "cat-monsters",
        "cat-monsters-cs687",
        "cliff-walking",
        "cliff-walking-terminal",
        "acrobot",
    ] {
        assert!(
            out.lines().any(|l| l.starts_with(id)),
            "{id} missing:\n{out}"
        );
    }
    assert!(out.contains("SCCCCCCCCCCG"));
}

#[test]
fn solve_reports_the_published_gridworld_value() {
    let report = json(&["solve", "--env", "gridworld", "--gamma", "0.9", "--json"]);
    assert!((report["v_start"].as_f64().unwrap() - 4.0187).abs() < 1e-4);
    assert_eq!(report["converged"], true);
    let values = report["values"].as_array().unwrap();
    assert_eq!(values.len(), 5);
    assert!(
        values[2][2].is_null() && values[3][2].is_null(),
        "obstacles are null"
    );
    let policy = report["policy"].as_array().unwrap();
    assert!(policy[4][4].is_null(), "the goal has no action");
    assert!(policy[2][2].is_null());
    // Next to the goal the only optimal move is into it.
    assert_eq!(policy[3][4], serde_json::json!(["down"]));
    assert!(report["v_random_start"].as_f64().unwrap() < report["v_start"].as_f64().unwrap());
}

#[test]
fn solve_uses_the_study_gamma_by_default() {
    assert_eq!(
        json(&["solve", "--env", "gridworld", "--json"])["gamma"],
        0.99
    );
    assert_eq!(
        json(&["solve", "--env", "cat-monsters", "--json"])["gamma"],
        0.925
    );
    assert_eq!(
        json(&["solve", "--env", "cliff-walking", "--json"])["gamma"],
        0.9
    );
}

#[test]
fn solve_text_draws_the_policy_with_ties() {
    let (code, out, _) = tinyrl(&["solve", "--env", "cliff-walking"]);
    assert_eq!(code, 0);
    assert!(out.contains("→↓"), "ties on the top rows are shown:\n{out}");
    assert!(out.contains("V*(start)"));
}

#[test]
fn model_is_a_complete_distribution_table() {
    let model = json(&["model", "--env", "cat-monsters", "--json"]);
    let states = model["states"].as_array().unwrap();
    assert_eq!(states.len(), 21);
    assert_eq!(
        model["actions"],
        serde_json::json!(["up", "right", "down", "left"])
    );
    for (s, by_action) in model["transitions"].as_array().unwrap().iter().enumerate() {
        let terminal = states[s]["terminal"].as_bool().unwrap();
        for outcomes in by_action.as_array().unwrap() {
            let total: f64 = outcomes
                .as_array()
                .unwrap()
                .iter()
                .map(|o| o["p"].as_f64().unwrap())
                .sum();
            if terminal {
                assert_eq!(total, 0.0);
            } else {
                assert!((total - 1.0).abs() < 1e-12);
            }
        }
    }
}

#[test]
fn rollout_floats_parse_back_to_the_core_states() {
    let from = "0.5,-1.25,3.0,-7.5";
    let report = json(&[
        "rollout",
        "--env",
        "acrobot",
        "--from",
        from,
        "--actions",
        "0,2,1",
        "--json",
    ]);
    let acrobot = Acrobot::default();
    let mut state = AcrobotState::new(0.5, -1.25, 3.0, -7.5).unwrap();
    let mut rng = tinyrl::rng::seeded(0);
    for (step, action) in report["steps"].as_array().unwrap().iter().zip([0, 2, 1]) {
        state = acrobot.step(&state, action, &mut rng).unwrap().state;
        let printed: Vec<f64> = step["state"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(
            printed,
            [state.theta1, state.theta2, state.omega1, state.omega2]
        );
    }
}

#[test]
fn rollout_reports_termination_and_truncation() {
    // From (2,11) moving down enters the goal.
    let report = json(&[
        "rollout",
        "--env",
        "cliff-walking",
        "--from",
        "2,11",
        "--actions",
        "down,down",
        "--json",
    ]);
    let steps = report["steps"].as_array().unwrap();
    assert_eq!(steps.len(), 1, "the episode ends at the goal");
    assert_eq!(steps[0]["terminated"], true);
    let report = json(&[
        "rollout",
        "--env",
        "gridworld",
        "--actions",
        "up,up",
        "--time-limit",
        "2",
        "--json",
    ]);
    assert_eq!(report["steps"][1]["truncated"], true);
    assert_eq!(report["start"], serde_json::json!([0, 0]));
}

#[test]
fn bad_input_is_one_line_naming_the_value_with_exit_code_2() {
    let cases: &[(&[&str], &str)] = &[
        (&["solve", "--env", "pong"], "pong"),
        (&["solve", "--env", "acrobot"], "acrobot"),
        (&["solve", "--env", "gridworld", "--gamma", "0"], "(0, 1]"),
        (&["solve", "--env", "gridworld", "--gamma", "1.01"], "1.01"),
        (&["solve", "--env", "gridworld", "--gamma", "NaN"], "(0, 1]"),
        (&["solve", "--env", "gridworld", "--gamma", "abc"], "'abc'"),
        (&["solve", "--env", "gridworld", "--tol", "-1"], "-1"),
        (
            &[
                "rollout",
                "--env",
                "gridworld",
                "--from",
                "9,9",
                "--actions",
                "0",
            ],
            "(9, 9)",
        ),
        (
            &[
                "rollout",
                "--env",
                "gridworld",
                "--from",
                "2,2",
                "--actions",
                "0",
            ],
            "(2, 2)",
        ),
        (
            &[
                "rollout",
                "--env",
                "gridworld",
                "--from",
                "4,4",
                "--actions",
                "0",
            ],
            "terminal",
        ),
        (
            &[
                "rollout",
                "--env",
                "gridworld",
                "--from",
                "1",
                "--actions",
                "0",
            ],
            "'1'",
        ),
        (
            &["rollout", "--env", "gridworld", "--actions", "up,4"],
            "'4'",
        ),
        (
            &["rollout", "--env", "gridworld", "--actions", "up,,down"],
            "item 2",
        ),
        (&["rollout", "--env", "acrobot", "--actions", "3"], "'3'"),
        (
            &[
                "rollout",
                "--env",
                "acrobot",
                "--from",
                "4,0,0,0",
                "--actions",
                "0",
            ],
            "4,0,0,0",
        ),
        (
            &[
                "rollout",
                "--env",
                "acrobot",
                "--from",
                "NaN,0,0,0",
                "--actions",
                "0",
            ],
            "NaN",
        ),
        (&["solve"], "--env"),
    ];
    for (args, named) in cases {
        let (code, out, err) = tinyrl(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert!(out.is_empty(), "{args:?} printed {out}");
        assert_eq!(err.trim_end().lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(named), "{args:?}: {err} does not name {named}");
    }
}

/// Every command the top-level help lists has a help of its own.
#[test]
fn help_is_available_for_every_command() {
    let (code, top, _) = tinyrl(&["--help"]);
    assert_eq!(code, 0);
    let commands: Vec<&str> = top
        .lines()
        .skip_while(|l| *l != "Commands:")
        .skip(1)
        .take_while(|l| !l.is_empty())
        .filter(|l| l.starts_with("  ") && !l.starts_with("   "))
        .filter_map(|l| l.split_whitespace().next())
        .filter(|&c| c != "help")
        .collect();
    assert_eq!(commands.len(), 11, "{top}");
    for command in commands {
        let (code, out, _) = tinyrl(&[command, "--help"]);
        assert_eq!(code, 0);
        assert!(
            out.contains(&format!("Usage: tinyrl {command}")),
            "{command}"
        );
    }
}

//! `tinyrl train`, run in-process: the JSON summary against the core's oracles (value
//! iteration, exact policy evaluation of the policy it prints), the files it writes, results
//! independent of the thread count and of the number of runs, and one-line errors with exit
//! code 2 for bad hyperparameters.

use serde_json::Value;
use tinyrl::actor_critic::ActorCriticLambdaConfig;
use tinyrl::env::{Action, CLIFF_WALKING, Cell, EnvId, Environment, GRIDWORLD, GridWorld};
use tinyrl::model::{
    DeterministicPolicy, TabularModel, Tolerance, evaluate_policy, greedy_actions,
};
use tinyrl_tests::{json, tinyrl, v_star};

/// The same command on a pool of `threads` threads.
fn on_threads(threads: usize, args: &[&str]) -> Value {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| json(args))
}

/// The policy of a JSON run as one action per state (terminal states 0).
fn policy_table(grid: &GridWorld, run: &Value) -> Vec<u8> {
    let rows = run["policy"].as_array().unwrap();
    assert_eq!(rows.len(), usize::from(grid.rows()));
    (0..grid.num_states())
        .map(|s| {
            let cell = grid.cell_of(s).unwrap();
            let entry = &rows[usize::from(cell.row)][usize::from(cell.col)];
            match entry.as_str() {
                Some(name) => Action::ALL.iter().position(|a| a.name() == name).unwrap() as u8,
                None => {
                    assert!(grid.is_terminal_index(s), "state {s} has no action");
                    0
                }
            }
        })
        .collect()
}

fn median(mut xs: Vec<f64>) -> f64 {
    xs.sort_by(f64::total_cmp);
    let n = xs.len();
    if n % 2 == 1 {
        xs[n / 2]
    } else {
        (xs[n / 2 - 1] + xs[n / 2]) / 2.0
    }
}

#[test]
fn gridworld_actor_critic_reaches_98_percent_and_its_json_is_consistent() {
    let report = json(&[
        "train",
        "--algo",
        "actor-critic",
        "--env",
        "gridworld",
        "--json",
    ]);
    assert_eq!(report["env"], "gridworld");
    assert_eq!(report["algo"], "actor-critic");
    let settings = &report["settings"];
    assert_eq!(settings["episodes"], 2000);
    assert_eq!(settings["runs"], 5);
    assert_eq!(settings["gamma"], 0.95);
    assert_eq!(settings["training_starts"], "layout");
    assert!(settings.get("lambda").is_none() && settings.get("tilings").is_none());

    let v = v_star(&GRIDWORLD, 0.95);
    let start = GRIDWORLD.start_index();
    assert!((report["v_star_start"].as_f64().unwrap() - v[start]).abs() < 1e-9);
    let runs = report["runs"].as_array().unwrap();
    assert_eq!(runs.len(), 5);
    let mut greedy = Vec::new();
    for (i, run) in runs.iter().enumerate() {
        assert_eq!(run["run"], i);
        assert_eq!(run["seed"], 0);
        // The printed policy, evaluated independently, is worth what the summary says.
        let table = policy_table(&GRIDWORLD, run);
        let mut values = vec![0.0; GRIDWORLD.num_states()];
        let policy = DeterministicPolicy(&table);
        evaluate_policy(&GRIDWORLD, 0.95, &policy, Tolerance::default(), &mut values).unwrap();
        let stated = run["v_greedy_start"].as_f64().unwrap();
        assert!((values[start] - stated).abs() < 1e-9, "run {i}");
        // Its optimal-action count agrees with value iteration's action sets.
        let optimal = (0..GRIDWORLD.num_states())
            .filter(|&s| !GRIDWORLD.is_terminal_index(s))
            .filter(|&s| {
                greedy_actions(&GRIDWORLD, 0.95, &v, s, 1e-9)
                    .unwrap()
                    .contains(usize::from(table[s]))
            })
            .count();
        assert_eq!(run["optimal_actions"], optimal, "run {i}");
        assert_eq!(run["states"], 22);
        // The softmax policy is worth at most V*.
        assert!(run["v_stochastic_start"].as_f64().unwrap() <= v[start] + 1e-9);
        assert!(run.get("eval_mean_return_greedy").is_none());
        greedy.push(stated);
    }
    let medians = &report["medians"];
    assert_eq!(
        medians["v_greedy_start"].as_f64().unwrap(),
        median(greedy.clone())
    );
    assert!(
        median(greedy.clone()) >= 0.98 * v[start],
        "{greedy:?} vs 0.98·{}",
        v[start]
    );
    // Walls and the goal have no action.
    let policy = runs[0]["policy"].as_array().unwrap();
    assert!(policy[2][2].is_null() && policy[4][4].is_null());
}

#[test]
fn cliff_walking_trains_from_uniform_starts_and_is_judged_from_the_start() {
    let report = json(&[
        "train",
        "--algo",
        "actor-critic-lambda",
        "--env",
        "cliff-walking",
        "--episodes",
        "300",
        "--runs",
        "2",
        "--json",
    ]);
    assert_eq!(report["settings"]["training_starts"], "uniform");
    // The core's default λ for Cliff Walking.
    let lambda = ActorCriticLambdaConfig::for_env(EnvId::CliffWalking).lambda;
    assert_eq!(report["settings"]["lambda"], lambda);
    let v = v_star(&CLIFF_WALKING, 0.9);
    let start = CLIFF_WALKING.index_of(Cell::new(3, 0)).unwrap();
    assert!((report["v_star_start"].as_f64().unwrap() - v[start]).abs() < 1e-9);
    for run in report["runs"].as_array().unwrap() {
        assert!(run["v_greedy_start"].as_f64().unwrap() <= v[start] + 1e-9);
    }
}

/// Walks the deterministic Cliff Walking with `actions` from every cell: whether the goal is
/// reached from all of them (a walk that ends does so within as many moves as there are
/// states).
fn ends_from_every_cell(actions: &[u8]) -> bool {
    let mut rng = tinyrl::rng::seeded(0);
    (0..CLIFF_WALKING.num_states()).all(|s| {
        let mut cell = CLIFF_WALKING.cell_of(s).unwrap();
        for _ in 0..CLIFF_WALKING.num_states() {
            if CLIFF_WALKING.is_terminal(&cell) {
                return true;
            }
            let action = usize::from(actions[CLIFF_WALKING.index_of(cell).unwrap()]);
            cell = CLIFF_WALKING.step(&cell, action, &mut rng).unwrap().state;
        }
        CLIFF_WALKING.is_terminal(&cell)
    })
}

#[test]
fn whether_the_greedy_policy_ends_everywhere_agrees_with_walking_it() {
    // Short training with fixed settings: at seed 0 some runs end everywhere, some still loop.
    let report = json(&[
        "train",
        "--algo",
        "reinforce",
        "--env",
        "cliff-walking",
        "--episodes",
        "800",
        "--runs",
        "6",
        "--alpha-policy",
        "0.2",
        "--alpha-value",
        "0.05",
        "--entropy",
        "0.1",
        "--normalise",
        "0.03",
        "--actor-weight",
        "discounted",
        "--json",
    ]);
    assert_eq!(report["settings"]["normalise"], 0.03);
    let runs = report["runs"].as_array().unwrap();
    let walked: Vec<bool> = runs
        .iter()
        .map(|run| ends_from_every_cell(&policy_table(&CLIFF_WALKING, run)))
        .collect();
    let stated: Vec<bool> = runs
        .iter()
        .map(|run| run["greedy_ends_everywhere"].as_bool().unwrap())
        .collect();
    assert_eq!(stated, walked);
    assert!(
        walked.contains(&true) && walked.contains(&false),
        "{walked:?}"
    );
    let ending = walked.iter().filter(|&&e| e).count();
    assert_eq!(report["runs_greedy_ends_everywhere"], ending);
}

#[test]
fn acrobot_reports_means_over_exactly_the_eval_episodes() {
    let report = json(&[
        "train",
        "--algo",
        "reinforce",
        "--env",
        "acrobot",
        "--episodes",
        "5",
        "--runs",
        "3",
        "--eval",
        "4",
        "--tilings",
        "4",
        "--table-size",
        "512",
        "--json",
    ]);
    let settings = &report["settings"];
    assert_eq!(
        (
            &settings["tilings"],
            &settings["tiles"],
            &settings["table_size"],
            &settings["eval"]
        ),
        (
            &Value::from(4),
            &Value::from(6),
            &Value::from(512),
            &Value::from(4)
        )
    );
    assert!(report.get("v_star_start").is_none());
    let runs = report["runs"].as_array().unwrap();
    let mut greedy = Vec::new();
    for run in runs {
        assert!(run.get("policy").is_none());
        for key in ["eval_mean_return_stochastic", "eval_mean_return_greedy"] {
            // Each Acrobot return is a whole number (−1 per step, 0 on the terminating step),
            // so a mean over exactly `--eval 4` of them is a whole number of quarters; a mean
            // over any other count (the default 100, say) of four episodes is not, except by
            // a coincidence these seeds do not hit.
            let r = run[key].as_f64().unwrap();
            let quarters = r * 4.0;
            assert_eq!(
                quarters,
                quarters.round(),
                "{key} {r}: not a mean of 4 returns"
            );
            assert!((-500.0..=-1.0).contains(&r), "{key} {r}");
        }
        greedy.push(run["eval_mean_return_greedy"].as_f64().unwrap());
    }
    assert_eq!(
        report["medians"]["eval_mean_return_greedy"]
            .as_f64()
            .unwrap(),
        median(greedy)
    );
}

#[test]
fn results_are_the_same_on_one_and_two_threads_and_for_any_number_of_runs() {
    for args in [
        &[
            "train",
            "--algo",
            "actor-critic-lambda",
            "--env",
            "acrobot",
            "--episodes",
            "4",
            "--runs",
            "3",
            "--eval",
            "3",
            "--json",
        ][..],
        &[
            "train",
            "--algo",
            "reinforce",
            "--env",
            "cat-monsters",
            "--episodes",
            "100",
            "--runs",
            "4",
            "--seed",
            "9",
            "--json",
        ][..],
    ] {
        let one = on_threads(1, args);
        let two = on_threads(2, args);
        assert_eq!(one, two, "{args:?}");
        // Run 0 does not depend on how many runs there are (a unit of work of `reproduce`).
        let mut single: Vec<&str> = args.to_vec();
        let runs = single.iter().position(|&a| a == "--runs").unwrap();
        single[runs + 1] = "1";
        let alone = json(&single);
        assert_eq!(alone["runs"][0], one["runs"][0], "{args:?}");
        // Another seed gives other runs.
        let mut other: Vec<&str> = args
            .iter()
            .filter(|&&a| a != "--seed" && a != "9")
            .copied()
            .collect();
        other.extend(["--seed", "12345"]);
        assert_ne!(json(&other)["runs"], one["runs"], "{args:?}");
    }
}

#[test]
fn out_writes_the_csv_the_summary_and_the_plots() {
    let dir = std::env::temp_dir().join(format!("tinyrl-cli-train-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let dir_text = dir.to_str().unwrap();
    let args = [
        "train",
        "--algo",
        "actor-critic",
        "--env",
        "cat-monsters",
        "--episodes",
        "600",
        "--runs",
        "2",
        "--out",
        dir_text,
    ];
    let (code, text, err) = tinyrl(&args);
    assert_eq!(code, 0, "{err}");
    for name in [
        "episodes.csv",
        "summary.json",
        "return.svg",
        "policy_loss.svg",
        "value_loss.svg",
        "policy.svg",
    ] {
        let path = dir.join(name);
        assert!(
            text.contains(&format!("wrote {}", path.display())),
            "{text}"
        );
        let body = std::fs::read_to_string(&path).unwrap();
        if name.ends_with(".svg") {
            assert!(body.starts_with("<svg") && body.trim_end().ends_with("</svg>"));
        }
    }
    // 600 episodes are drawn as windows of 3.
    let curve = std::fs::read_to_string(dir.join("return.svg")).unwrap();
    assert!(curve.contains("the mean of 3 episodes"), "caption");

    let csv = std::fs::read_to_string(dir.join("episodes.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines[0], "run,episode,return,length,policy_loss,value_loss");
    assert_eq!(lines.len(), 1 + 2 * 600);
    assert!(lines[1].starts_with("0,1,") && lines[1200].starts_with("1,600,"));
    for line in &lines[1..] {
        let fields: Vec<f64> = line.split(',').map(|f| f.parse().unwrap()).collect();
        assert_eq!(fields.len(), 6, "{line}");
        assert!(fields.iter().all(|x| x.is_finite()), "{line}");
        // Cat vs Monsters pays at most +10 per episode and runs at most 1000 steps.
        assert!(
            fields[2] <= 10.0 && (1.0..=1000.0).contains(&fields[3]),
            "{line}"
        );
        assert!(fields[5] >= 0.0, "value loss δ²/2 {line}");
    }
    // The summary on disk is what --json prints.
    let mut json_args = args[..args.len() - 2].to_vec();
    json_args.push("--json");
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary, json(&json_args));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn text_shows_the_policy_beside_value_iteration() {
    let (code, text, err) = tinyrl(&[
        "train",
        "--algo",
        "reinforce",
        "--env",
        "gridworld",
        "--episodes",
        "50",
        "--runs",
        "3",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(text.contains("value iteration (ties shown)"), "{text}");
    assert!(text.contains("greedy policy, run"), "{text}");
    assert!(text.contains("V*(start) = 6.3930"), "{text}");
    assert!(text.contains("optimal actions"), "{text}");
}

#[test]
fn bad_hyperparameters_exit_2_with_one_line_naming_the_value() {
    let base = ["train", "--algo", "actor-critic-lambda", "--env", "acrobot"];
    for (extra, expected) in [
        (&["--alpha-policy", "-0.1"][..], "-0.1"),
        (&["--alpha-value", "NaN"], "NaN"),
        // Infinite in the learners' f32 steps.
        (&["--alpha-policy", "1e40"], "alpha_policy 1e40"),
        (&["--entropy", "1e39"], "entropy coefficient 1e39"),
        (&["--lambda", "1.5"], "1.5"),
        (&["--lambda", "-0.5"], "-0.5"),
        (&["--gamma", "0"], "gamma 0"),
        (&["--entropy", "-1"], "-1"),
        (&["--tilings", "0"], "tilings 0"),
        (&["--tilings", "33"], "tilings 33"),
        (&["--tiles", "0"], "tiles 0"),
        (&["--table-size", "4"], "table size 4"),
        (&["--table-size", "100000000"], "100000000"),
        (&["--decay", "0.5"], "'0.5'"),
        (&["--decay", "2/10"], "decay factor 2"),
        (&["--decay", "0.5/0"], "every 0"),
        (&["--decay", "x/y"], "'x/y'"),
        (&["--entropy-decay", "0/250"], "decay factor 0"),
        (&["--entropy-decay", "0.5"], "'0.5'"),
        (&["--actor-weight", "half"], "'half'"),
        (&["--eval", "0"], "0"),
        (&["--episodes", "0"], "0"),
        (&["--velocity-span", "0,5"], "0 is out of range"),
        (&["--velocity-span", "2.5"], "'2.5'"),
        (&["--velocity-span", "1,inf"], "inf"),
        (&["--idle-preference", "inf"], "--idle-preference inf"),
        // Text that is not a number is named with what is allowed, as every count is.
        (
            &["--gamma", "x"],
            "'x' is not a number: it must be in (0, 1]",
        ),
        (
            &["--lambda", "half"],
            "'half' is not a number: it must be in [0, 1]",
        ),
        (
            &["--alpha-value", ""],
            "'' is not a number: it must be a number >= 0",
        ),
        (&["--idle-preference", "a"], "'a' is not a number"),
    ] {
        let args: Vec<&str> = base.iter().chain(extra).copied().collect();
        let (code, out, err) = tinyrl(&args);
        assert_eq!(code, 2, "{extra:?}: {err}");
        assert!(out.is_empty(), "{extra:?}");
        assert_eq!(err.lines().count(), 1, "{extra:?}: {err}");
        assert!(err.contains(expected), "{extra:?}: {err}");
    }
    for (args, expected) in [
        (
            &[
                "train",
                "--algo",
                "actor-critic",
                "--env",
                "acrobot",
                "--lambda",
                "0.5",
            ][..],
            "--lambda",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "gridworld",
                "--tilings",
                "4",
            ],
            "--tilings",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "gridworld",
                "--eval",
                "10",
            ],
            "--eval",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "cliff-walking",
                "--normalise",
                "1.5",
            ],
            "normalise rate 1.5",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "gridworld",
                "--state-scale",
                "1500/3",
                "--normalise",
                "0",
            ],
            "--state-scale needs --normalise above 0",
        ),
        (
            &[
                "train",
                "--algo",
                "actor-critic",
                "--env",
                "cliff-walking",
                "--normalise",
                "0.1",
            ],
            "--normalise",
        ),
        (
            &[
                "train",
                "--algo",
                "actor-critic",
                "--env",
                "cliff-walking",
                "--velocity-span",
                "2,4",
            ],
            "--velocity-span",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "cat-monsters",
                "--state-scale",
                "100/0",
            ],
            "--state-scale: state-scale clip 0",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "cliff-walking",
                "--state-scale",
                "100/3",
            ],
            "--state-scale: a per-state scale over 38 features",
        ),
        (
            &[
                "train",
                "--algo",
                "actor-critic",
                "--env",
                "cat-monsters",
                "--state-scale",
                "100/3",
            ],
            "--state-scale",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "cat-monsters",
                "--state-scale",
                "on",
            ],
            "'on' is not a state scale",
        ),
        (
            &[
                "train",
                "--algo",
                "actor-critic",
                "--env",
                "cat-monsters",
                "--restore-entropy",
                "on",
            ],
            "--restore-entropy is not allowed with --algo actor-critic",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "acrobot",
                "--sharpen",
                "800/1000/0.5",
            ],
            "--sharpen: sharpen factor 0.5",
        ),
        (
            &[
                "train",
                "--algo",
                "actor-critic",
                "--env",
                "acrobot",
                "--sharpen",
                "800/1000/1.004",
            ],
            "--sharpen",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "cat-monsters",
                "--restore-entropy",
                "yes",
            ],
            "'yes' is not a switch",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "acrobot",
                "--sharpen",
                "800/1.004",
            ],
            "'800/1.004' is not a sharpening",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "acrobot",
                "--sharpen",
                "1000/800/1.004",
            ],
            "'1000/800/1.004' is not a sharpening",
        ),
        (
            &[
                "train",
                "--algo",
                "actor-critic",
                "--env",
                "cliff-walking",
                "--first-visit",
                "on",
            ],
            "--first-visit is not allowed with --algo actor-critic",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "acrobot",
                "--first-visit",
                "on",
            ],
            "--first-visit: first-visit policy steps over 196608 state-actions",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "gridworld",
                "--velocity-tiles",
                "2/24",
            ],
            "--velocity-tiles is not allowed with --env gridworld",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "acrobot",
                "--velocity-tiles",
                "2x24",
            ],
            "'2x24' is not a velocity tiling",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "acrobot",
                "--velocity-tiles",
                "13/24",
            ],
            "--velocity-tiles: 8 tilings and 2 x 13 velocity tilings are too many",
        ),
        (
            &[
                "train",
                "--algo",
                "reinforce",
                "--env",
                "acrobot",
                "--velocity-tiles",
                "2/0",
            ],
            "--velocity-tiles: tiles 0 is not allowed",
        ),
        (&["train", "--algo", "sarsa", "--env", "gridworld"], "sarsa"),
        (&["train", "--algo", "reinforce", "--env", "pong"], "pong"),
    ] {
        let (code, _, err) = tinyrl(args);
        assert_eq!(code, 2, "{args:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{args:?}: {err}");
        assert!(err.contains(expected), "{args:?}: {err}");
    }
}

#[test]
fn help_documents_the_defaults_of_every_environment() {
    let (code, text, _) = tinyrl(&["train", "--help"]);
    assert_eq!(code, 0);
    assert!(text.contains("Defaults"), "{text}");
    // One row per (environment, algorithm): its fields, e.g. the β decay of Actor-Critic on
    // Cat vs Monsters (0.5/500) and the lack of one on Acrobot.
    let row = |env: &str, algo: &str| -> Vec<String> {
        text.lines()
            .map(|l| l.split_whitespace().map(String::from).collect::<Vec<_>>())
            .find(|f| f.len() == 10 && f[0] == env && f[1] == algo)
            .unwrap_or_else(|| panic!("no row for {env} {algo}:\n{text}"))
    };
    assert_eq!(row("cat-monsters", "actor-critic")[7], "0.5/500");
    assert_eq!(row("acrobot", "actor-critic-lambda")[7], "-");
    assert_eq!(row("cliff-walking", "reinforce")[8], "0.03");
    assert_eq!(row("gridworld", "actor-critic")[9], "2000");
    // REINFORCE leaves Cat vs Monsters' trap late and gets 1000 more episodes there.
    assert_eq!(row("cat-monsters", "reinforce")[9], "3000");
    assert_eq!(row("cat-monsters", "actor-critic")[9], "2000");
    assert_eq!(row("cat-monsters-cs687", "reinforce")[9], "2000");
    let words = text.split_whitespace().collect::<Vec<_>>().join(" ");
    assert!(
        words.contains(
            "Step sizes are constant by default, but decay (--decay) for cat-monsters \
             actor-critic (0.5/1000), cat-monsters actor-critic-lambda (0.5/500), \
             cat-monsters-cs687 actor-critic (0.5/1000), cat-monsters-cs687 actor-critic-lambda \
             (0.5/500);"
        ),
        "{words}"
    );
    assert!(
        words.contains(
            "evenly (--actor-weight even) for cliff-walking reinforce, cliff-walking \
             actor-critic, cliff-walking actor-critic-lambda, cliff-walking-terminal reinforce, \
             cliff-walking-terminal actor-critic, cliff-walking-terminal actor-critic-lambda."
        ),
        "{words}"
    );
    assert!(
        words.contains(
            "REINFORCE scales δ per state late in training (--state-scale) for cat-monsters \
             reinforce (1500/3), trains the episode after one cut by the time limit with the \
             undecayed β (--restore-entropy) for cat-monsters reinforce, steps its policy only \
             at each state-action's first visit in an episode (--first-visit) for cliff-walking \
             reinforce, cliff-walking-terminal reinforce, and sharpens its policy late in training (--sharpen) for acrobot reinforce (800/1000/1.004)."
        ),
        "{words}"
    );
}

/// REINFORCE on Acrobot sharpens θ in episodes 800 to 999 by default, nowhere else;
/// `--sharpen` sets or turns it off, the JSON and the text record it, and a sharpening that
/// starts after the last episode trains as none does.
#[test]
fn the_sharpening_is_a_default_and_an_option() {
    let cases = [
        ("acrobot", None, Some(vec![800.0, 1000.0, 1.004])),
        ("acrobot", Some("off"), None),
        ("gridworld", None, None),
        ("gridworld", Some("2/4/1.5"), Some(vec![2.0, 4.0, 1.5])),
    ];
    assert_reinforce_setting(("--sharpen", "before every episode from"), cases, |s| {
        numbers_of(s, "sharpen", &["from", "until", "factor"])
    });
    let runs = |value| short_reinforce_runs("gridworld", "--sharpen", value);
    assert_eq!(runs("5/9/2"), runs("off"));
    assert_ne!(runs("1/9/2"), runs("off"));
}

/// REINFORCE on Acrobot adds 2 tilings × 24 tiles of each velocity by default, the
/// Actor-Critics none; `--velocity-tiles` sets or turns them off for any learner, the JSON and
/// the text record them, and they change the runs.
#[test]
fn the_velocity_tilings_are_a_default_and_an_option() {
    let cases = [
        ("reinforce", None, Some(vec![2.0, 24.0])),
        ("reinforce", Some("off"), None),
        ("actor-critic-lambda", None, None),
        ("actor-critic-lambda", Some("1/12"), Some(vec![1.0, 12.0])),
    ];
    for (algo, value, expected) in cases {
        let settings = settings_of_short_run(
            (algo, "acrobot"),
            value.map(|v| ("--velocity-tiles", v)),
            ("tiles of each velocity", expected.is_some()),
        );
        let read = numbers_of(&settings, "velocity_tiles", &["tilings", "tiles"]);
        assert_eq!(read, expected, "{algo} {value:?}");
    }
    let runs = |value| short_reinforce_runs("acrobot", "--velocity-tiles", value);
    assert_ne!(runs("2/24"), runs("off"));
    assert_eq!(runs("2/24"), short_reinforce_runs("acrobot", "--seed", "0"));
}

/// AC(λ) on Acrobot starts the zero-torque action's weights at −0.5 by default, the other
/// learners at 0; `--idle-preference` sets it for any learner, the JSON and the text record it
/// (0 is recorded as none), it changes the runs, and the grids refuse it.
#[test]
fn the_idle_preference_is_a_default_and_an_option() {
    let cases = [
        ("actor-critic-lambda", None, Some(-0.5)),
        ("actor-critic-lambda", Some("0"), None),
        ("reinforce", None, None),
        ("actor-critic", Some("-1.5"), Some(-1.5)),
    ];
    for (algo, value, expected) in cases {
        let settings = settings_of_short_run(
            (algo, "acrobot"),
            value.map(|v| ("--idle-preference", v)),
            ("zero torque's weights starting at", expected.is_some()),
        );
        assert_eq!(
            settings["idle_preference"].as_f64(),
            expected,
            "{algo} {value:?}"
        );
    }
    let runs = |value| {
        let mut args = one_short_run("actor-critic-lambda", "acrobot");
        args.extend(["--idle-preference", value, "--json"]);
        json(&args)["runs"].clone()
    };
    assert_ne!(runs("0"), runs("-0.5"));
    let mut args = one_short_run("actor-critic-lambda", "acrobot");
    args.push("--json");
    assert_eq!(json(&args)["runs"], runs("-0.5"));
    let mut grid = one_short_run("actor-critic-lambda", "gridworld");
    grid.extend(["--idle-preference", "-0.5"]);
    let (code, _, err) = tinyrl(&grid);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("--idle-preference is not allowed with --env gridworld"),
        "{err}"
    );
}

/// REINFORCE on Cat vs Monsters scales δ per state from episode 1500 by default, nowhere else;
/// `--state-scale` sets or turns it off, the JSON and the text record it, and off trains as
/// the one running scale does.
#[test]
fn the_state_scale_is_a_default_and_an_option() {
    let cases = [
        ("cat-monsters", None, Some(vec![1500.0, 3.0])),
        ("cat-monsters", Some("off"), None),
        ("cat-monsters-cs687", None, None),
        ("gridworld", Some("2/2.5"), Some(vec![2.0, 2.5])),
    ];
    assert_reinforce_setting(("--state-scale", "per state from episode"), cases, |s| {
        numbers_of(s, "state_scale", &["from", "clip"])
    });
    // From episode 0 the per-state scale changes a 5-episode run; from episode 5 it does not.
    let runs = |value| short_reinforce_runs("cat-monsters", "--state-scale", value);
    assert_eq!(runs("5/3"), runs("off"));
    assert_ne!(runs("0/0.5"), runs("off"));
}

/// REINFORCE on Cat vs Monsters restores the undecayed β after a cut episode by default,
/// nowhere else; `--restore-entropy` turns it on or off, and the JSON and the text record it.
/// Over 20 episodes with β halved after each, it changes Cliff Walking's run (whose first
/// episodes run into the time limit) and not the gridworld's (whose episodes all end).
#[test]
fn the_entropy_restore_is_a_default_and_an_option() {
    let cases = [
        ("cat-monsters", None, Some(true)),
        ("cat-monsters", Some("off"), None),
        ("cat-monsters-cs687", None, None),
        ("gridworld", Some("on"), Some(true)),
    ];
    let text = "undecayed β after an episode cut short";
    assert_reinforce_setting(("--restore-entropy", text), cases, |s| {
        s.get("restore_entropy").and_then(Value::as_bool)
    });
    let runs = |env, restore| {
        json(&[
            "train",
            "--algo",
            "reinforce",
            "--env",
            env,
            "--episodes",
            "20",
            "--runs",
            "1",
            "--entropy-decay",
            "0.5/1",
            "--restore-entropy",
            restore,
            "--json",
        ])["runs"]
            .clone()
    };
    assert_ne!(runs("cliff-walking", "on"), runs("cliff-walking", "off"));
    assert_eq!(runs("gridworld", "on"), runs("gridworld", "off"));
}

/// REINFORCE on both Cliff Walkings steps its policy only at first visits by default (the
/// help test checks cliff-walking-terminal's), nowhere else; `--first-visit` turns it on or off, and the JSON and the text record it. It changes
/// Cliff Walking's short run (whose first episodes revisit cells) and, on, the gridworld's.
#[test]
fn first_visit_policy_steps_are_a_default_and_an_option() {
    let cases = [
        ("cliff-walking", None, Some(true)),
        ("cliff-walking", Some("off"), None),
        ("gridworld", None, None),
        ("gridworld", Some("on"), Some(true)),
    ];
    let text = "policy steps at first visits only";
    assert_reinforce_setting(("--first-visit", text), cases, |s| {
        s.get("first_visit").and_then(Value::as_bool)
    });
    for env in ["cliff-walking", "gridworld"] {
        let runs = |value| short_reinforce_runs(env, "--first-visit", value);
        assert_ne!(runs("on"), runs("off"), "{env}");
    }
}

/// Cliff Walking's defaults weight the actor's steps evenly, the others by γ^t; `--actor-weight`
/// overrides either way, and the JSON records the weighting only when it is even.
#[test]
fn the_actor_weight_is_a_default_and_an_option() {
    for (env, flag, expected) in [
        ("cliff-walking", None, Some("even")),
        ("cliff-walking", Some("discounted"), None),
        ("gridworld", None, None),
        ("gridworld", Some("even"), Some("even")),
    ] {
        let settings = settings_of_short_run(
            ("actor-critic", env),
            flag.map(|f| ("--actor-weight", f)),
            ("actor steps weighted evenly", expected.is_some()),
        );
        assert_eq!(
            settings.get("actor_weight").and_then(Value::as_str),
            expected,
            "{env} {flag:?}"
        );
    }
}

/// For each case (environment, the value of `flag` if given, the setting expected or `None`
/// for absent): `read` finds the expected setting in the JSON of a short REINFORCE run, and
/// its text line shows `text` exactly when the setting is there.
fn assert_reinforce_setting<T: PartialEq + std::fmt::Debug>(
    (flag, text): (&str, &str),
    cases: [(&str, Option<&str>, Option<T>); 4],
    read: impl Fn(&Value) -> Option<T>,
) {
    for (env, value, expected) in cases {
        let settings = settings_of_short_run(
            ("reinforce", env),
            value.map(|v| (flag, v)),
            (text, expected.is_some()),
        );
        assert_eq!(read(&settings), expected, "{env} {flag} {value:?}");
    }
}

/// The numbers `fields` of the JSON setting `key`, or `None` when the setting is absent.
fn numbers_of(settings: &Value, key: &str, fields: &[&str]) -> Option<Vec<f64>> {
    let record = &settings[key];
    (!record.is_null()).then(|| fields.iter().map(|f| record[f].as_f64().unwrap()).collect())
}

/// The runs of `one_short_run("reinforce", env)` with `flag` set to `value`.
fn short_reinforce_runs(env: &str, flag: &str, value: &str) -> Value {
    let mut args = one_short_run("reinforce", env);
    args.extend([flag, value, "--json"]);
    json(&args)["runs"].clone()
}

/// The JSON `settings` of `one_short_run(algo, env)` with `option` (a flag and its value) if
/// given, after checking that its text report mentions `phrase` exactly when `shown`.
fn settings_of_short_run(
    (algo, env): (&str, &str),
    option: Option<(&str, &str)>,
    (phrase, shown): (&str, bool),
) -> Value {
    let mut args = one_short_run(algo, env);
    if let Some((flag, value)) = option {
        args.extend([flag, value]);
    }
    let (code, text, err) = tinyrl(&args);
    assert_eq!(code, 0, "{args:?}: {err}");
    assert_eq!(text.contains(phrase), shown, "{args:?}: {text}");
    args.push("--json");
    json(&args)["settings"].clone()
}

/// The arguments of one 5-episode training run, for checks of settings rather than results.
fn one_short_run<'a>(algo: &'a str, env: &'a str) -> Vec<&'a str> {
    vec![
        "train",
        "--algo",
        algo,
        "--env",
        env,
        "--episodes",
        "5",
        "--runs",
        "1",
    ]
}

/// On Cat vs Monsters AC(λ) halves its step sizes every 500 episodes by default and
/// Actor-Critic every 1000, REINFORCE there and the other environments keep them constant;
/// `--decay` overrides it.
#[test]
fn the_step_decay_is_a_default_and_an_option() {
    for (algo, env, flag, expected) in [
        (
            "actor-critic-lambda",
            "cat-monsters",
            None,
            Some((0.5, 500)),
        ),
        ("actor-critic", "cat-monsters", None, Some((0.5, 1000))),
        ("actor-critic", "gridworld", None, None),
        ("reinforce", "cat-monsters", None, None),
        ("actor-critic-lambda", "gridworld", None, None),
        (
            "actor-critic-lambda",
            "cat-monsters",
            Some("0.7/100"),
            Some((0.7, 100)),
        ),
    ] {
        let mut args = one_short_run(algo, env);
        args.push("--json");
        if let Some(decay) = flag {
            args.extend(["--decay", decay]);
        }
        let decay = &json(&args)["settings"]["decay"];
        let found = (!decay.is_null()).then(|| {
            (
                decay["factor"].as_f64().unwrap(),
                decay["every"].as_u64().unwrap(),
            )
        });
        assert_eq!(found, expected, "{args:?}");
    }
}

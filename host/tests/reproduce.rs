//! `tinyrl reproduce --quick` as a user runs it: the real binary, its files, its independence
//! from the number of jobs, and a run killed midway then resumed.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn tinyrl() -> Command {
    Command::new(env!("CARGO_BIN_EXE_tinyrl"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tinyrl-reproduce-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn reproduce(out: &Path, extra: &[&str]) {
    let status = tinyrl()
        .args(["reproduce", "--quick", "--out"])
        .arg(out)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .unwrap();
    assert!(status.success(), "tinyrl reproduce {extra:?} failed");
}

/// Every file under `dir` but the journal's, by relative path: what the report consists of.
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut found = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            let relative = path.strip_prefix(dir).unwrap().to_path_buf();
            if path.is_dir() {
                stack.push(path);
            } else if !relative.starts_with("journal") {
                found.insert(relative, std::fs::read(&path).unwrap());
            }
        }
    }
    found
}

#[test]
fn quick_report_is_complete_and_every_file_is_well_formed() {
    let out = scratch("complete");
    reproduce(&out, &[]);
    let page = std::fs::read_to_string(out.join("index.html")).unwrap();
    assert!(
        !page.contains("http://") && !page.contains("https://"),
        "the page loads nothing from elsewhere"
    );
    let sources: Vec<&str> = page
        .split("src=\"")
        .skip(1)
        .filter_map(|s| s.split('"').next())
        .collect();
    assert!(sources.len() >= 20, "only {} figures", sources.len());
    for source in sources {
        let svg =
            std::fs::read_to_string(out.join(source)).unwrap_or_else(|e| panic!("{source}: {e}"));
        let doc = roxmltree::Document::parse(&svg).unwrap_or_else(|e| panic!("{source}: {e}"));
        assert_eq!(doc.root_element().tag_name().name(), "svg", "{source}");
    }
    let links: Vec<&str> = page
        .split("href=\"data/")
        .skip(1)
        .filter_map(|s| s.split('"').next())
        .collect();
    assert!(!links.is_empty());
    for link in links {
        let mut reader = csv::Reader::from_path(out.join("data").join(link)).unwrap();
        let width = reader.headers().unwrap().len();
        assert!(width >= 2, "{link}: header {width} wide");
        let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
        assert!(!rows.is_empty(), "{link} has no rows");
        assert!(rows.iter().all(|r| r.len() == width), "{link}: ragged rows");
    }
    std::fs::remove_dir_all(out).unwrap();
}

#[test]
fn results_do_not_depend_on_the_number_of_jobs() {
    let (one, two) = (scratch("jobs1"), scratch("jobs2"));
    reproduce(&one, &["--jobs", "1"]);
    reproduce(&two, &["--jobs", "2"]);
    let (a, b) = (files(&one), files(&two));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (path, bytes) in &a {
        assert!(
            bytes == &b[path],
            "{} differs between --jobs 1 and --jobs 2",
            path.display()
        );
    }
    std::fs::remove_dir_all(one).unwrap();
    std::fs::remove_dir_all(two).unwrap();
}

#[test]
fn a_run_killed_midway_resumes_to_the_same_report() {
    let (whole, killed) = (scratch("whole"), scratch("killed"));
    reproduce(&whole, &["--jobs", "2"]);
    let mut child = tinyrl()
        .args(["reproduce", "--quick", "--jobs", "1", "--out"])
        .arg(&killed)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let journal = killed.join("journal/learning");
    let started = Instant::now();
    let finished_units = || walk_count(&journal);
    while finished_units() < 3 && started.elapsed() < Duration::from_secs(120) {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL: no chance to clean up
    child.wait().unwrap();
    assert!(
        !killed.join("index.html").exists(),
        "the run finished before it could be killed"
    );
    // Without --resume the partial journal is refused, so nothing is mixed by accident.
    let refused = tinyrl()
        .args(["reproduce", "--quick", "--out"])
        .arg(&killed)
        .output()
        .unwrap();
    assert_eq!(refused.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&refused.stderr).contains("--resume"));
    reproduce(&killed, &["--resume"]);
    let (a, b) = (files(&whole), files(&killed));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (path, bytes) in &a {
        assert!(
            bytes == &b[path],
            "{} differs after the resume",
            path.display()
        );
    }
    std::fs::remove_dir_all(whole).unwrap();
    std::fs::remove_dir_all(killed).unwrap();
}

fn walk_count(dir: &Path) -> usize {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return 0;
    };
    entries
        .filter_map(Result::ok)
        .map(|e| {
            if e.path().is_dir() {
                walk_count(&e.path())
            } else {
                usize::from(e.path().extension().is_some_and(|x| x == "json"))
            }
        })
        .sum()
}

fn copy_tree(from: &Path, to: &Path) {
    for entry in std::fs::read_dir(from).unwrap() {
        let path = entry.unwrap().path();
        let target = to.join(path.file_name().unwrap());
        if path.is_dir() {
            std::fs::create_dir_all(&target).unwrap();
            copy_tree(&path, &target);
        } else {
            std::fs::copy(&path, &target).unwrap();
        }
    }
}

#[test]
fn shards_gathered_into_one_journal_render_the_same_report_without_recomputing() {
    let (whole, first, second) = (scratch("unsharded"), scratch("shard1"), scratch("shard2"));
    reproduce(&whole, &[]);
    reproduce(&first, &["--shard", "1/2"]);
    reproduce(&second, &["--shard", "2/2"]);
    assert!(!first.join("index.html").exists(), "a shard only computes");
    copy_tree(&second.join("journal"), &first.join("journal"));
    let output = tinyrl()
        .args(["reproduce", "--quick", "--out"])
        .arg(&first)
        .output()
        .unwrap();
    assert!(output.status.success());
    assert!(
        String::from_utf8_lossy(&output.stdout).contains("computed 0 units"),
        "nothing is recomputed"
    );
    let (a, b) = (files(&whole), files(&first));
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (path, bytes) in &a {
        assert!(
            bytes == &b[path],
            "{} differs when gathered from shards",
            path.display()
        );
    }
    for dir in [whole, first, second] {
        std::fs::remove_dir_all(dir).unwrap();
    }
}

/// A reader that stops early (`tinyrl … | head`) is no failure: the command ends quietly with
/// exit 0, as `ls | head` does.
#[test]
fn a_closed_stdout_ends_quietly() {
    for args in [
        &["model", "--env", "cliff-walking", "--json"][..],
        &["solve", "--env", "gridworld"],
    ] {
        let mut child = tinyrl()
            .args(args)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        drop(child.stdout.take()); // closed before the first write
        let output = child.wait_with_output().unwrap();
        assert_eq!(output.status.code(), Some(0), "{args:?}");
        assert!(
            output.stderr.is_empty(),
            "{args:?}: {}",
            String::from_utf8_lossy(&output.stderr)
        );
    }
}

/// A journal record that is not its unit's result — unknown fields (the two records the
/// issue tried), or the right fields with a learning curve shorter than the settings' — is
/// named in a warning and computed again; the report comes out as from a clean journal.
#[test]
fn a_record_that_is_not_its_units_result_is_computed_again() {
    let clean = scratch("clean");
    reproduce(&clean, &[]);
    let learning = "journal/learning/gridworld/reinforce/run-0.json";
    let read = |record: &str| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(clean.join(record)).unwrap()).unwrap()
    };
    // The real record with every list cut to its first entry.
    let mut short = read(learning);
    for list in [
        "return",
        "length",
        "policy_loss",
        "value_loss",
        "truncated",
        "overflow",
    ] {
        short[list].as_array_mut().unwrap().truncate(1);
    }
    // An Acrobot pool point's chunk that says it ran with another pool.
    let pool = "journal/mcts-pool/acrobot/best/keep/p1/chunk-0.json";
    let mut other_pool = read(pool);
    other_pool["pool"] = (other_pool["pool"].as_u64().unwrap() + 1).into();
    for (i, (record, broken)) in [
        (learning, r#"{"bogus": 1}"#.to_string()),
        (learning, r#"{"return": [1.0], "bogus": 1}"#.to_string()),
        (learning, short.to_string()),
        (pool, other_pool.to_string()),
    ]
    .iter()
    .enumerate()
    {
        let original = std::fs::read_to_string(clean.join(record)).unwrap();
        let dir = scratch(&format!("broken{i}"));
        let status = Command::new("cp")
            .arg("-r")
            .arg(&clean)
            .arg(&dir)
            .status()
            .unwrap();
        assert!(status.success());
        std::fs::write(dir.join(record), broken).unwrap();
        let output = tinyrl()
            .args(["reproduce", "--quick", "--resume", "--out"])
            .arg(&dir)
            .output()
            .unwrap();
        let (stdout, stderr) = (
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr),
        );
        assert!(output.status.success(), "{broken}: {stderr}");
        assert!(
            stderr.contains(&format!("warning: {}", dir.join(record).display())),
            "{broken}: the warning names the file: {stderr}"
        );
        assert!(stdout.contains("computed 1 units"), "{broken}: {stdout}");
        assert_eq!(
            std::fs::read_to_string(dir.join(record)).unwrap(),
            original,
            "{broken}: recomputed"
        );
        assert!(files(&dir) == files(&clean), "{broken}: the report differs");
        std::fs::remove_dir_all(dir).unwrap();
    }
    std::fs::remove_dir_all(clean).unwrap();
}

/// A `journal/settings.json` that is not a settings record is bad input, as a journal of other
/// settings is: exit 2 and one line naming the file.
#[test]
fn a_journal_whose_settings_do_not_parse_is_refused() {
    let dir = scratch("bad-settings");
    std::fs::create_dir_all(dir.join("journal")).unwrap();
    std::fs::write(dir.join("journal/settings.json"), "{oops").unwrap();
    let output = tinyrl()
        .args(["reproduce", "--quick", "--resume", "--out"])
        .arg(&dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.trim().lines().count(), 1, "{stderr}");
    assert!(stderr.contains("journal/settings.json"), "{stderr}");
    std::fs::remove_dir_all(dir).unwrap();
}

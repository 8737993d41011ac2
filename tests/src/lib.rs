//! Helpers shared by the integration tests in `tests/`: the command line run in-process.

use serde_json::Value;

/// Runs `tinyrl ARGS…` in-process; returns (exit code, stdout, stderr).
pub fn tinyrl(args: &[&str]) -> (u8, String, String) {
    let (mut out, mut err) = (Vec::new(), Vec::new());
    let code = tinyrl_host::run(
        std::iter::once("tinyrl").chain(args.iter().copied()),
        &mut out,
        &mut err,
    );
    (
        code,
        String::from_utf8(out).unwrap(),
        String::from_utf8(err).unwrap(),
    )
}

/// Runs `tinyrl ARGS…`, which must succeed, and parses its standard output as JSON.
pub fn json(args: &[&str]) -> Value {
    let (code, out, err) = tinyrl(args);
    assert_eq!(code, 0, "{args:?}: {err}");
    serde_json::from_str(&out).unwrap()
}

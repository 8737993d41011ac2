//! The `tinyrl` command line; everything is in the library so tests can run it in-process.

use std::process::ExitCode;

fn main() -> ExitCode {
    let code = tinyrl_host::run(
        std::env::args_os(),
        &mut std::io::stdout(),
        &mut std::io::stderr(),
    );
    ExitCode::from(code)
}

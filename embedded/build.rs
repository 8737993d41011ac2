//! Copies the selected board's `memory.x` to `OUT_DIR`, where `link.x` (cortex-m-rt) finds it.

use std::{env, fs, path::PathBuf};

const BOARDS: [&str; 3] = ["lm3s6965evb", "mps2-an386", "microbit"];

fn main() {
    let selected: Vec<&str> = BOARDS
        .into_iter()
        .filter(|b| {
            env::var_os(format!(
                "CARGO_FEATURE_{}",
                b.replace('-', "_").to_uppercase()
            ))
            .is_some()
        })
        .collect();
    let [board] = selected[..] else {
        panic!(
            "select exactly one board feature out of {BOARDS:?} (got {selected:?}), e.g. \
             `cargo build --release --target thumbv7m-none-eabi --features lm3s6965evb`"
        );
    };
    let source = PathBuf::from("boards").join(board).join("memory.x");
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy(&source, out.join("memory.x")).expect("copy memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed={}", source.display());
    println!("cargo:rerun-if-changed=build.rs");
}

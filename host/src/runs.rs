//! Running independent units of work (runs, states, episodes) in parallel.
//!
//! Each unit gets its index and derives its own random stream from it
//! (`tinyrl::rng::stream(seed, index)`), and results come back in index order, so the output
//! is the same for any number of threads.

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;
use std::io::IsTerminal;

/// A progress bar on stderr when it is a terminal; hidden otherwise.
pub(crate) fn progress_bar(len: u64, label: &str) -> ProgressBar {
    if !std::io::stderr().is_terminal() {
        return ProgressBar::with_draw_target(Some(len), ProgressDrawTarget::hidden());
    }
    let bar = ProgressBar::new(len);
    let style = ProgressStyle::with_template(
        "{prefix:>12} [{bar:30}] {pos}/{len} {elapsed_precise} eta {eta}",
    )
    .unwrap_or_else(|_| ProgressStyle::default_bar())
    .progress_chars("=> ");
    bar.set_style(style);
    bar.set_prefix(label.to_string());
    bar
}

/// `f(0), f(1), …, f(n − 1)` computed in parallel, in index order, with a progress bar.
pub(crate) fn parallel_map<T, F>(n: usize, label: &str, f: F) -> Vec<T>
where
    T: Send,
    F: Fn(usize) -> T + Sync,
{
    let bar = progress_bar(n as u64, label);
    let results = (0..n)
        .into_par_iter()
        .map(|i| {
            let result = f(i);
            bar.inc(1);
            result
        })
        .collect();
    bar.finish_and_clear();
    results
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn results_come_back_in_index_order() {
        let squares = parallel_map(100, "test", |i| i * i);
        assert_eq!(squares, (0..100).map(|i| i * i).collect::<Vec<_>>());
    }
}

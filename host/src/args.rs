//! Value parsers shared by the commands. Each refuses bad input with one line naming the
//! value and what is allowed; clap prefixes it with the option's name.

use std::fmt;
use std::str::FromStr;
use tinyrl::env::{EnvId, GridWorld};

/// Bad input found after parsing (a state off the grid, say): reported on one line, exit 2.
#[derive(Debug)]
pub(crate) struct UsageError(pub String);

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// Returns early from a command with a [`UsageError`].
macro_rules! usage {
    ($($arg:tt)*) => {
        return Err($crate::args::UsageError(format!($($arg)*)).into())
    };
}
pub(crate) use usage;

fn ids(filter: impl Fn(EnvId) -> bool) -> String {
    EnvId::ALL
        .into_iter()
        .filter(|&id| filter(id))
        .map(EnvId::name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// Any environment id.
pub(crate) fn env_id(text: &str) -> Result<EnvId, String> {
    EnvId::from_name(text).ok_or_else(|| {
        format!(
            "unknown environment '{text}': allowed are {}",
            ids(|_| true)
        )
    })
}

/// An environment with a tabular model (a grid world): its id and its world.
#[derive(Clone, Copy, Debug)]
pub(crate) struct GridEnv {
    pub(crate) id: EnvId,
    pub(crate) world: &'static GridWorld,
}

/// An environment with a tabular model (a grid world), by its id.
pub(crate) fn grid_env(text: &str) -> Result<GridEnv, String> {
    let grids = || ids(|id| id.grid().is_some());
    let id = EnvId::from_name(text)
        .ok_or_else(|| format!("unknown environment '{text}': allowed are {}", grids()))?;
    let world = id
        .grid()
        .ok_or_else(|| format!("'{id}' has no tabular model: allowed are {}", grids()))?;
    Ok(GridEnv { id, world })
}

/// Parses a number and checks it with `ok`; both failures name the value and `allowed`.
fn checked<T: FromStr + fmt::Display + Copy>(
    text: &str,
    allowed: &str,
    ok: impl Fn(T) -> bool,
) -> Result<T, String> {
    let trimmed = text.trim();
    // A number the type cannot hold (a negative count, 2^32 for a u32) is out of range, not
    // "not a number"; one it holds, written as a float (1e3), is told how to write it.
    let x: T = trimmed.parse().map_err(|_| match trimmed.parse::<f64>() {
        Ok(y) if y.is_finite() && y.fract() != 0.0 => {
            format!("{trimmed} is not a whole number: {allowed}")
        }
        Ok(y) if y.is_finite() && y.to_string().parse::<T>().is_ok() => {
            format!("{trimmed} is not written as a whole number (write {y}): {allowed}")
        }
        Ok(_) => format!("{trimmed} is out of range: {allowed}"),
        Err(_) => format!("'{text}' is not a number: {allowed}"),
    })?;
    if ok(x) {
        Ok(x)
    } else {
        Err(format!("{x} is out of range: {allowed}"))
    }
}

/// A discount factor in (0, 1].
pub(crate) fn gamma(text: &str) -> Result<f64, String> {
    checked(text, "gamma must be a number in (0, 1]", |g: f64| {
        g > 0.0 && g <= 1.0
    })
}

/// A finite number > 0.
pub(crate) fn positive(text: &str) -> Result<f64, String> {
    checked(text, "it must be a finite number > 0", |x: f64| {
        x > 0.0 && x.is_finite()
    })
}

/// A finite number ≥ 0.
pub(crate) fn non_negative(text: &str) -> Result<f64, String> {
    checked(text, "it must be a finite number >= 0", |x: f64| {
        x >= 0.0 && x.is_finite()
    })
}

/// Any number, for options whose range the core checks and names (`tinyrl train`'s
/// hyperparameters); text that is not one is refused naming `allowed`.
pub(crate) fn number(
    allowed: &'static str,
) -> impl Fn(&str) -> Result<f64, String> + Clone + Send + Sync + 'static {
    move |text| checked(text, allowed, |_: f64| true)
}

/// A whole number ≥ 1.
pub(crate) fn count(text: &str) -> Result<u32, String> {
    checked(
        text,
        "it must be a whole number from 1 to 4294967295",
        |n: u32| n >= 1,
    )
}

/// A whole number that fits in 32 bits, for sizes the core checks further (tilings, tiles).
pub(crate) fn whole(text: &str) -> Result<u32, String> {
    checked(
        text,
        "it must be a whole number from 0 to 4294967295",
        |_: u32| true,
    )
}

/// A base seed: any whole number that fits in 64 bits.
pub(crate) fn seed(text: &str) -> Result<u64, String> {
    checked(
        text,
        "a seed must be a whole number from 0 to 18446744073709551615",
        |_: u64| true,
    )
}

/// A comma-separated list, each item parsed by `item`; empty items are refused.
pub(crate) fn list<T>(
    text: &str,
    item: impl Fn(&str) -> Result<T, String>,
) -> Result<Vec<T>, String> {
    text.split(',')
        .enumerate()
        .map(|(i, part)| {
            let part = part.trim();
            if part.is_empty() {
                Err(format!(
                    "item {} of '{text}' is empty: give a comma-separated list",
                    i + 1
                ))
            } else {
                item(part)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gamma_names_the_value_and_the_range() {
        assert_eq!(gamma("0.5"), Ok(0.5));
        assert_eq!(gamma("1"), Ok(1.0));
        let e = gamma("1.5").unwrap_err();
        assert!(e.contains("1.5") && e.contains("(0, 1]"), "{e}");
        assert!(gamma("NaN").is_err());
        assert!(gamma("0").is_err());
        assert!(gamma("x").unwrap_err().contains("'x'"));
    }

    #[test]
    fn lists_refuse_empty_items() {
        assert_eq!(list("1, 2,3", count), Ok(vec![1, 2, 3]));
        assert!(list("1,,3", count).unwrap_err().contains("item 2"));
        assert!(list("1,0", count).is_err());
    }

    #[test]
    fn out_of_range_is_told_apart_from_not_a_number() {
        assert!(count("-1").unwrap_err().starts_with("-1 is out of range"));
        let e = count("4294967296").unwrap_err();
        assert!(e.starts_with("4294967296 is out of range"), "{e}");
        assert!(count("1.5").unwrap_err().contains("not a whole number"));
        assert!(count("abc").unwrap_err().contains("'abc' is not a number"));
        let e = count("1e3").unwrap_err();
        assert!(
            e.starts_with("1e3 is not written as a whole number (write 1000)"),
            "{e}"
        );
        assert!(
            count("1e10")
                .unwrap_err()
                .starts_with("1e10 is out of range")
        );
        assert!(seed("-1").unwrap_err().contains("out of range"));
        assert_eq!(seed("18446744073709551615"), Ok(u64::MAX));
    }

    #[test]
    fn grid_ids_refuse_acrobot() {
        assert!(
            grid_env("acrobot")
                .unwrap_err()
                .contains("no tabular model")
        );
        assert_eq!(grid_env("gridworld").unwrap().id, EnvId::Gridworld);
    }
}

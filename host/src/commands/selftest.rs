//! `tinyrl selftest`: the core's self-test workload on the host, printing exactly the lines the
//! Cortex-M firmware prints (`embedded/run.sh` compares them part by part).

use clap::ValueEnum;
use std::io::Write;
use tinyrl::selftest::{self, Size, Storage};

/// Arguments of `tinyrl selftest`.
#[derive(Clone, Debug, clap::Args)]
pub(crate) struct Args {
    /// Workload size: `small` is what the micro:bit runs, `full` what the other boards run.
    #[arg(long, value_enum, default_value_t = SizeArg::Full)]
    pub(crate) size: SizeArg,
}

/// The command-line spelling of [`Size`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub(crate) enum SizeArg {
    /// The reduced workload.
    Small,
    /// The whole workload.
    Full,
}

impl From<SizeArg> for Size {
    fn from(size: SizeArg) -> Self {
        match size {
            SizeArg::Small => Size::Small,
            SizeArg::Full => Size::Full,
        }
    }
}

/// Runs the workload and writes one `part …` line per part, then the `summary …` line.
pub(crate) fn run(args: &Args, out: &mut dyn Write) -> anyhow::Result<()> {
    // Boxed (about 48 KB of pools and weights); the firmware keeps it in a `static`.
    let mut storage: Box<Storage> = Box::new(Storage::new());
    let mut written = Ok(());
    let summary = selftest::run(args.size.into(), &mut storage, |part| {
        if written.is_ok() {
            written = writeln!(out, "{part}");
        }
    })?;
    written?;
    writeln!(out, "{summary}")?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        args: Args,
    }

    fn output(argv: &[&str]) -> String {
        let cli = Cli::try_parse_from(argv).unwrap();
        let mut out = Vec::new();
        run(&cli.args, &mut out).unwrap();
        String::from_utf8(out).unwrap()
    }

    fn is_digest(s: &str) -> bool {
        s.len() == 16
            && s.bytes()
                .all(|b| b.is_ascii_digit() || (b'a'..=b'f').contains(&b))
    }

    #[test]
    fn prints_one_line_per_part_then_the_summary() {
        let text = output(&["selftest", "--size", "small"]);
        let lines: Vec<&str> = text.lines().collect();
        let (summary, parts) = lines.split_last().unwrap();
        for line in parts {
            let fields: Vec<&str> = line.split(' ').collect();
            assert!(fields.len() == 3 && fields[0] == "part", "{line}");
            assert!(is_digest(fields[2]), "{line}");
        }
        let expected = format!("summary small parts={} digest=", parts.len());
        assert!(summary.starts_with(&expected), "{summary}");
        assert!(is_digest(&summary[expected.len()..]), "{summary}");
    }

    #[test]
    fn defaults_to_full_and_refuses_other_sizes() {
        assert!(output(&["selftest"]).contains("\nsummary full parts="));
        assert!(Cli::try_parse_from(["selftest", "--size", "huge"]).is_err());
    }
}

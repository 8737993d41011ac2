//! Writing results: files are written whole or not at all (a temporary file in the same
//! directory, then a rename), so an interrupted run never leaves half a file behind.

use crate::args::UsageError;
use anyhow::Context;
use serde::Serialize;
use std::io::Write;
use std::path::Path;

/// Writes `bytes` to `path` atomically, creating the parent directories.
pub(crate) fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let name = path
        .file_name()
        .and_then(|n| n.to_str())
        .unwrap_or("output");
    let temporary = dir.join(format!(".{name}.{}.tmp", std::process::id()));
    let written = std::fs::File::create(&temporary)
        .and_then(|mut file| file.write_all(bytes).and_then(|()| file.sync_all()));
    if let Err(e) = written.and_then(|()| std::fs::rename(&temporary, path)) {
        let _ = std::fs::remove_file(&temporary);
        return Err(e).with_context(|| format!("cannot write {}", path.display()));
    }
    Ok(())
}

/// Checks, before any work, that the directory `dir` given as `option` exists or can be
/// created and takes files: an unwritable `--out` is bad input (exit 2), found in a moment,
/// not after a long run.
///
/// # Errors
///
/// A [`UsageError`] naming the option, the directory and why.
pub(crate) fn check_dir(option: &str, dir: &Path) -> Result<(), UsageError> {
    let probe = dir.join(format!(".tinyrl-probe.{}", std::process::id()));
    std::fs::create_dir_all(dir)
        .and_then(|()| std::fs::File::create(&probe))
        .and_then(|_| std::fs::remove_file(&probe))
        .map_err(|e| {
            UsageError(format!(
                "{option} {} cannot be written ({e}): give a directory you can write to",
                dir.display()
            ))
        })
}

/// [`check_dir`] for the directory a file given as `option` goes into (`.` for a bare name),
/// and that `path` is not a directory itself, which the final rename could not replace.
///
/// # Errors
///
/// As [`check_dir`], or a [`UsageError`] naming a `path` that is a directory.
pub(crate) fn check_file(option: &str, path: &Path) -> Result<(), UsageError> {
    if path.is_dir() {
        return Err(UsageError(format!(
            "{option} {} is a directory: give the path of a file to write",
            path.display()
        )));
    }
    let parent = path.parent().filter(|d| !d.as_os_str().is_empty());
    check_dir(option, parent.unwrap_or(Path::new(".")))
}

/// A CSV document: a header and rows of already formatted fields.
pub(crate) fn csv_bytes<R, F>(header: &[&str], rows: R) -> anyhow::Result<Vec<u8>>
where
    R: IntoIterator<Item = F>,
    F: IntoIterator,
    F::Item: AsRef<[u8]>,
{
    let mut writer = csv::Writer::from_writer(Vec::new());
    writer.write_record(header)?;
    for row in rows {
        writer.write_record(row)?;
    }
    Ok(writer.into_inner().map_err(|e| e.into_error())?)
}

/// Writes `value` to `out` as pretty-printed JSON and a newline.
pub(crate) fn print_json<T: Serialize + ?Sized>(
    out: &mut dyn Write,
    value: &T,
) -> anyhow::Result<()> {
    serde_json::to_writer_pretty(&mut *out, value)?;
    writeln!(out)?;
    Ok(())
}

/// Writes `value` to `path` atomically as pretty-printed JSON.
pub(crate) fn write_json<T: Serialize + ?Sized>(path: &Path, value: &T) -> anyhow::Result<()> {
    let mut bytes = serde_json::to_vec_pretty(value)?;
    bytes.push(b'\n');
    write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn atomic_write_replaces_whole_files_and_leaves_no_temporary() {
        let dir = std::env::temp_dir().join(format!("tinyrl-output-{}", std::process::id()));
        let path = dir.join("nested/a.csv");
        write_atomic(&path, &csv_bytes(&["x", "y"], [["1", "2"]]).unwrap()).unwrap();
        write_atomic(&path, b"x,y\n3,4\n").unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "x,y\n3,4\n");
        let names: Vec<_> = std::fs::read_dir(dir.join("nested")).unwrap().collect();
        assert_eq!(names.len(), 1);
        std::fs::remove_dir_all(dir).unwrap();
    }
}

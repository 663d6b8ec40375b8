//! Writing results so that nothing is lost.
//!
//! * A report directory is replaced as a whole or not at all
//!   ([`ReportDir`]): the files are written into a fresh staging directory
//!   beside it, then swapped in by renames in the same parent directory, so an
//!   interrupt, a full disk or a failed run leaves the old report intact and a
//!   new report never mixes with files of an older one.
//! * One file is replaced atomically ([`AtomicFile`], [`write_file`]): written
//!   to a temporary file beside it, flushed to disk, then renamed over it.
//! * The destination is checked, and a report directory locked against a
//!   second writer (an OS file lock the kernel releases with the process),
//!   before any work starts: a symlink is refused (never followed), so is a
//!   path that names or contains an input file, an existing file where a
//!   directory is wanted, and a non-empty directory that is not a quadstep
//!   report (it has no [`MARKER`] file), so `--out` can never wipe an
//!   unrelated directory. Single files are not locked: the last writer wins,
//!   each write whole.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use thiserror::Error;

/// One rendered file of a report: its name inside the report directory and its bytes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReportFile {
    /// File name (no directory part).
    pub name: String,
    /// Contents.
    pub bytes: Vec<u8>,
}

impl ReportFile {
    /// A file named `name` holding `text`.
    pub fn text(name: impl Into<String>, text: impl Into<String>) -> Self {
        Self { name: name.into(), bytes: text.into().into_bytes() }
    }
}

/// Why an output could not be written (nothing was replaced).
#[derive(Debug, Error)]
pub enum OutputError {
    /// The destination is a symbolic link.
    #[error("{0} is a symbolic link: refusing to write through it (give the real path)")]
    Symlink(PathBuf),
    /// The destination names or holds an input of the same command.
    #[error("{out} would overwrite the input {input}: choose another output")]
    OverwritesInput {
        /// The output asked for.
        out: PathBuf,
        /// The input it would destroy.
        input: PathBuf,
    },
    /// A directory was asked for where a file exists, or the reverse.
    #[error("{path} exists and is not a {wanted}")]
    WrongKind {
        /// The path.
        path: PathBuf,
        /// "directory" or "regular file".
        wanted: &'static str,
    },
    /// Another process holds the lock of this destination.
    #[error("{out} is being written by another quadstep right now (it holds {lock}); wait for it to finish")]
    Locked {
        /// The destination.
        out: PathBuf,
        /// The lock file.
        lock: PathBuf,
    },
    /// The destination is a directory that is not a quadstep report.
    #[error(
        "{0} exists and is not a quadstep report (no {MARKER} in it): refusing to replace it; give a new or empty directory"
    )]
    NotAReport(PathBuf),
    /// The new report is complete but could not be moved into place.
    #[error("the new report could not replace {out}; it is complete in {staging}")]
    Swap {
        /// The destination.
        out: PathBuf,
        /// Where the new report was kept.
        staging: PathBuf,
        /// The OS error.
        source: io::Error,
    },
    /// A file-system operation failed.
    #[error("{what} {path}")]
    Io {
        /// What was being done.
        what: &'static str,
        /// On which path.
        path: PathBuf,
        /// The OS error.
        source: io::Error,
    },
}

fn io_err<'a>(what: &'static str, path: &'a Path) -> impl FnOnce(io::Error) -> OutputError + 'a {
    move |source| OutputError::Io { what, path: path.to_path_buf(), source }
}

/// `name` of `path`, or an error for a path without one (`/`, `..`).
fn file_name(path: &Path) -> Result<String, OutputError> {
    path.file_name().map(|n| n.to_string_lossy().into_owned()).ok_or_else(|| OutputError::Io {
        what: "cannot write to",
        path: path.to_path_buf(),
        source: io::Error::new(io::ErrorKind::InvalidInput, "the path has no file name"),
    })
}

fn parent_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// A sibling of `path` in the same directory: `.<name>.<tag>`.
fn sibling(path: &Path, tag: &str) -> Result<PathBuf, OutputError> {
    Ok(parent_of(path).join(format!(".{}.{tag}", file_name(path)?)))
}

/// Refuse a symlink at `path` and any input that `path` is, or contains.
fn check_destination(path: &Path, inputs: &[&Path]) -> Result<(), OutputError> {
    if fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink()) {
        return Err(OutputError::Symlink(path.to_path_buf()));
    }
    let parent = parent_of(path);
    let Ok(parent) = fs::canonicalize(&parent) else { return Ok(()) };
    let out = parent.join(file_name(path)?);
    for input in inputs {
        if let Ok(i) = fs::canonicalize(input)
            && (i == out || i.starts_with(&out))
        {
            return Err(OutputError::OverwritesInput { out: path.to_path_buf(), input: input.to_path_buf() });
        }
    }
    Ok(())
}

/// An exclusive OS lock (`flock`) on `.<name>.lock` beside a destination,
/// held while the file is open: the kernel drops it when the process ends,
/// however it ends, so there is no stale lock to clear. The (empty) lock
/// file itself stays.
#[derive(Debug)]
struct Lock {
    _file: File,
}

impl Lock {
    fn take(out: &Path) -> Result<Self, OutputError> {
        let path = sibling(out, "lock")?;
        let file = OpenOptions::new()
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io_err("cannot create the lock", &path))?;
        match file.try_lock() {
            Ok(()) => Ok(Self { _file: file }),
            Err(fs::TryLockError::WouldBlock) => Err(OutputError::Locked { out: out.to_path_buf(), lock: path }),
            Err(fs::TryLockError::Error(e)) => Err(io_err("cannot lock", &path)(e)),
        }
    }
}

/// The marker every report directory carries: a directory without it is
/// not a quadstep report and is never replaced (or deleted) by one.
pub const MARKER: &str = ".quadstep-report";

/// A report directory being prepared: checked and locked before the work,
/// replaced as a whole by [`ReportDir::commit`]. Dropped without a commit,
/// it leaves the old report as it was.
#[derive(Debug)]
pub struct ReportDir {
    out: PathBuf,
    _lock: Lock,
}

impl ReportDir {
    /// Check `out` (a directory, to be replaced) against the command's
    /// `inputs`, create its parent, and lock it. Call before the study runs.
    pub fn prepare(out: &Path, inputs: &[&Path]) -> Result<Self, OutputError> {
        // `a/b/.` and `a/b/` name `a/b`: rebuild the path from parent and name.
        let out = &parent_of(out).join(file_name(out)?);
        check_destination(out, inputs)?;
        if fs::metadata(out).is_ok_and(|m| !m.is_dir()) {
            return Err(OutputError::WrongKind { path: out.to_path_buf(), wanted: "directory" });
        }
        let parent = parent_of(out);
        fs::create_dir_all(&parent).map_err(io_err("cannot create", &parent))?;
        let lock = Lock::take(out)?;
        let dir = Self { out: out.to_path_buf(), _lock: lock };
        dir.recover()?;
        // Only a report (or an empty directory) is ever replaced.
        if out.is_dir() && !out.join(MARKER).exists() {
            let empty = fs::read_dir(out).map_err(io_err("cannot read", out))?.next().is_none();
            if !empty {
                return Err(OutputError::NotAReport(out.to_path_buf()));
            }
        }
        // Prove now that the parent takes a new directory, not after the study.
        let probe = sibling(out, &format!("probe.{}", std::process::id()))?;
        fs::create_dir(&probe).map_err(io_err("cannot write into", &parent))?;
        fs::remove_dir(&probe).map_err(io_err("cannot remove", &probe))?;
        Ok(dir)
    }

    /// The destination.
    pub fn path(&self) -> &Path {
        &self.out
    }

    /// A swap interrupted between its two renames leaves the old report as
    /// `.<name>.old`: put it back.
    fn recover(&self) -> Result<(), OutputError> {
        let old = sibling(&self.out, "old")?;
        if old.is_dir() && !self.out.exists() {
            fs::rename(&old, &self.out).map_err(io_err("cannot restore the previous report from", &old))?;
        } else if old.is_dir() {
            fs::remove_dir_all(&old).map_err(io_err("cannot remove", &old))?;
        }
        let staging = sibling(&self.out, "staging")?;
        if staging.exists() {
            fs::remove_dir_all(&staging).map_err(io_err("cannot remove", &staging))?;
        }
        Ok(())
    }

    /// Write `files` (and the report marker) into a staging directory and
    /// swap it in for the old report (if any). On any error the old report is
    /// left as it was; if only the final swap fails, the new report is kept
    /// in the staging directory and the error names it.
    pub fn commit(self, files: &[ReportFile]) -> Result<(), OutputError> {
        let staging = sibling(&self.out, "staging")?;
        fs::create_dir(&staging).map_err(io_err("cannot create", &staging))?;
        let marker = ReportFile::text(
            MARKER,
            "This directory is a quadstep report: the next run that writes here replaces it whole.\n",
        );
        let written = (|| {
            for f in std::iter::once(&marker).chain(files) {
                let path = staging.join(&f.name);
                let mut file = File::create(&path).map_err(io_err("cannot create", &path))?;
                file.write_all(&f.bytes).map_err(io_err("cannot write", &path))?;
                file.sync_all().map_err(io_err("cannot write", &path))?;
            }
            Ok(())
        })();
        if let Err(e) = written {
            let _ = fs::remove_dir_all(&staging);
            return Err(e);
        }
        let old = sibling(&self.out, "old")?;
        let had_old = self.out.exists();
        if had_old && let Err(source) = fs::rename(&self.out, &old) {
            return Err(OutputError::Swap { out: self.out.clone(), staging, source });
        }
        if let Err(source) = fs::rename(&staging, &self.out) {
            if had_old {
                let _ = fs::rename(&old, &self.out);
            }
            return Err(OutputError::Swap { out: self.out.clone(), staging, source });
        }
        // The new report is in place; a leftover old copy is removed at the
        // next run (recover) if it cannot be now.
        if had_old {
            let _ = fs::remove_dir_all(&old);
        }
        Ok(())
    }
}

/// A file replaced atomically: written to `.<name>.tmp.<pid>.<ns>` beside it and
/// renamed over it by [`AtomicFile::commit`]; dropped without a commit, the
/// temporary file is removed and the old file is untouched.
#[derive(Debug)]
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    file: Option<io::BufWriter<File>>,
}

impl AtomicFile {
    /// Check `path` (a file) against the command's `inputs` and open the
    /// temporary file. Call before the work that produces the contents.
    pub fn create(path: &Path, inputs: &[&Path]) -> Result<Self, OutputError> {
        check_destination(path, inputs)?;
        if fs::metadata(path).is_ok_and(|m| !m.is_file()) {
            return Err(OutputError::WrongKind { path: path.to_path_buf(), wanted: "regular file" });
        }
        let parent = parent_of(path);
        fs::create_dir_all(&parent).map_err(io_err("cannot create", &parent))?;
        // pid and clock: a temporary file left by a killed run never blocks a new one.
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        let tmp = sibling(path, &format!("tmp.{}.{nanos}", std::process::id()))?;
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(io_err("cannot create a temporary file", &tmp))?;
        Ok(Self { path: path.to_path_buf(), tmp, file: Some(io::BufWriter::new(file)) })
    }

    /// Flush, sync and rename into place.
    pub fn commit(mut self) -> Result<(), OutputError> {
        if let Some(w) = self.file.take() {
            let f = w.into_inner().map_err(|e| io_err("cannot write", &self.tmp)(e.into_error()))?;
            f.sync_all().map_err(io_err("cannot write", &self.tmp))?;
        }
        fs::rename(&self.tmp, &self.path).map_err(io_err("cannot move into place", &self.path))
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        match self.file.as_mut() {
            Some(f) => f.write(buf),
            None => Err(io::Error::other("file already committed")),
        }
    }

    fn flush(&mut self) -> io::Result<()> {
        match self.file.as_mut() {
            Some(f) => f.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// Replace the file `dir/<file.name>` atomically with `file`'s bytes.
pub fn write_file(dir: &Path, file: &ReportFile, inputs: &[&Path]) -> Result<(), OutputError> {
    let mut f = AtomicFile::create(&dir.join(&file.name), inputs)?;
    f.write_all(&file.bytes).map_err(io_err("cannot write", &dir.join(&file.name)))?;
    f.commit()
}

/// `text` as a Markdown fenced code block that no backtick run in it can
/// close early (CommonMark: the fence is longer than any run inside).
pub fn code_block(lang: &str, text: &str) -> String {
    let longest = text.split(|c| c != '`').map(str::len).max().unwrap_or(0);
    let fence = "`".repeat(longest.max(2) + 1);
    format!("{fence}{lang}\n{text}\n{fence}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn code_blocks_cannot_be_closed_from_inside() {
        assert_eq!(code_block("sh", "quadstep a"), "```sh\nquadstep a\n```");
        let evil = "quadstep --out 'x\n```\n# injected'";
        let b = code_block("sh", evil);
        assert!(b.starts_with("````sh\n") && b.ends_with("\n````"), "{b}");
    }
}

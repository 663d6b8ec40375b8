//! Writing results so that nothing is lost: the I/O under every command
//! (the reports render [`ReportFile`]s; this module puts them on disk), and
//! a run's trace as CSV ([`trace`]).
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

pub mod trace;

use std::fs::{self, File, OpenOptions};
use std::io::{self, Write};
use std::path::{Path, PathBuf};

use thiserror::Error;

use crate::report::ReportFile;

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
    /// The destination of an output that is only ever created new exists.
    #[error("{0} exists: this command writes a new directory and never replaces one; give a path that does not exist")]
    Exists(PathBuf),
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

/// Refuse a destination whose directory, or one above it, is a file.
fn directory_or_absent(dir: &Path) -> Result<(), OutputError> {
    for d in dir.ancestors() {
        if fs::metadata(d).is_ok_and(|m| !m.is_dir()) {
            return Err(OutputError::WrongKind { path: d.to_path_buf(), wanted: "directory" });
        }
    }
    Ok(())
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

/// Write `files` into `dir` (which exists), each synced to disk.
fn write_all<'a>(dir: &Path, files: impl IntoIterator<Item = &'a ReportFile>) -> Result<(), OutputError> {
    for f in files {
        let path = dir.join(&f.name);
        // A name may hold a subdirectory (an exported crate's src/lib.rs), made here inside `dir`.
        if let Some(parent) = path.parent()
            && parent != dir
        {
            fs::create_dir_all(parent).map_err(io_err("cannot create", parent))?;
        }
        let mut file = File::create(&path).map_err(io_err("cannot create", &path))?;
        file.write_all(&f.bytes).map_err(io_err("cannot write", &path))?;
        file.sync_all().map_err(io_err("cannot write", &path))?;
    }
    Ok(())
}

/// A directory that must not exist yet (an export): checked and locked
/// before the work, then written by [`NewDir::commit`], which never
/// replaces or removes anything it did not make.
#[derive(Debug)]
pub struct NewDir {
    out: PathBuf,
    _lock: Lock,
}

impl NewDir {
    /// Check `out` (absent, not an input, its parent a directory that takes
    /// a new one), create its parent and lock it. Call before the work.
    pub fn prepare(out: &Path, inputs: &[&Path]) -> Result<Self, OutputError> {
        let out = &parent_of(out).join(file_name(out)?);
        check_destination(out, inputs)?;
        if fs::symlink_metadata(out).is_ok() {
            return Err(OutputError::Exists(out.to_path_buf()));
        }
        let parent = parent_of(out);
        directory_or_absent(&parent)?;
        fs::create_dir_all(&parent).map_err(io_err("cannot create", &parent))?;
        let lock = Lock::take(out)?;
        let probe = sibling(out, &format!("probe.{}", std::process::id()))?;
        fs::create_dir(&probe).map_err(io_err("cannot write into", &parent))?;
        fs::remove_dir(&probe).map_err(io_err("cannot remove", &probe))?;
        Ok(Self { out: out.to_path_buf(), _lock: lock })
    }

    /// The destination.
    pub fn path(&self) -> &Path {
        &self.out
    }

    /// Write `files` into the new directory. They are written and synced in
    /// a staging directory of this process's own (a name nobody else's can
    /// be: nothing that was there before is ever removed), then the
    /// destination is claimed with an atomic `mkdir`, which fails if anyone
    /// made it meanwhile, and the files are moved into it. On any error
    /// what this call made is removed and nothing else is touched.
    pub fn commit(self, files: &[ReportFile]) -> Result<(), OutputError> {
        let staging = sibling(&self.out, &format!("staging.{}", std::process::id()))?;
        fs::create_dir(&staging).map_err(io_err("cannot create", &staging))?;
        let mut claimed = false;
        let result = write_all(&staging, files).and_then(|()| {
            fs::create_dir(&self.out).map_err(|e| match e.kind() {
                io::ErrorKind::AlreadyExists => OutputError::Exists(self.out.clone()),
                _ => io_err("cannot create", &self.out)(e),
            })?;
            claimed = true;
            for f in files {
                let (from, to) = (staging.join(&f.name), self.out.join(&f.name));
                if let Some(parent) = to.parent()
                    && parent != self.out
                {
                    fs::create_dir_all(parent).map_err(io_err("cannot create", parent))?;
                }
                fs::rename(&from, &to).map_err(io_err("cannot move into place", &to))?;
            }
            Ok(())
        });
        let _ = fs::remove_dir_all(&staging);
        if result.is_err() && claimed {
            let _ = fs::remove_dir_all(&self.out);
        }
        result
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
        directory_or_absent(&parent)?;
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
        let written = write_all(&staging, std::iter::once(&marker).chain(files));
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

/// A file replaced atomically. The contents are kept in memory while the
/// work runs (up to [`SPILL_BYTES`]; a longer output, a long trace, goes on
/// into the temporary file); [`AtomicFile::commit`] writes them to
/// `.<name>.tmp.<pid>.<ns>` beside the destination, syncs and renames over
/// it. So an interrupt (a signal ends the process without unwinding) during
/// the work leaves nothing behind, and one during the commit (or after a
/// spill) leaves a temporary file that the next write to the same
/// destination removes (its process is gone). Dropped without a commit, the
/// temporary file (if any) is removed and the old file is untouched.
///
/// Two destinations are not files: `-` writes the contents to standard
/// output at the commit, and `/dev/null` discards them (neither is renamed).
#[derive(Debug)]
pub struct AtomicFile {
    dest: Dest,
    buf: Vec<u8>,
    /// The temporary file, once the contents outgrew [`SPILL_BYTES`].
    spill: Option<(PathBuf, io::BufWriter<File>)>,
}

/// The most bytes an [`AtomicFile`] keeps in memory before it writes on into
/// its temporary file: the size of a long trace, not of a report.
pub const SPILL_BYTES: usize = 64 << 20;

#[derive(Debug, Clone, PartialEq, Eq)]
enum Dest {
    File(PathBuf),
    Stdout,
    Discard,
}

/// The path that names standard output as a destination.
pub const STDOUT: &str = "-";

/// Whether `path` names standard output (`-`, or `/dev/stdout`).
pub fn is_stdout(path: &Path) -> bool {
    path.as_os_str() == STDOUT || path == Path::new("/dev/stdout")
}

/// Whether `path` is the null device (it discards what is written).
pub fn is_null_device(path: &Path) -> bool {
    path == Path::new("/dev/null") || fs::canonicalize(path).is_ok_and(|p| p == Path::new("/dev/null"))
}

/// Remove the temporary files that killed writers of `path` left beside it
/// (`.<name>.tmp.<pid>.<ns>` whose process no longer runs).
fn remove_stale_temporaries(path: &Path) {
    let (Ok(name), parent) = (file_name(path), parent_of(path)) else { return };
    let prefix = format!(".{name}.tmp.");
    let Ok(entries) = fs::read_dir(&parent) else { return };
    for e in entries.flatten() {
        let n = e.file_name().to_string_lossy().into_owned();
        let Some(rest) = n.strip_prefix(&prefix) else { continue };
        let Some(pid) = rest.split('.').next().and_then(|p| p.parse::<u32>().ok()) else { continue };
        let alive = pid == std::process::id() || Path::new(&format!("/proc/{pid}")).exists();
        if !alive {
            let _ = fs::remove_file(e.path());
        }
    }
}

impl AtomicFile {
    /// Check `path` (a file, `-` or `/dev/null`) against the command's
    /// `inputs`, prove that its directory takes a new file, and start
    /// collecting the contents. Call before the work that produces them.
    pub fn create(path: &Path, inputs: &[&Path]) -> Result<Self, OutputError> {
        if is_stdout(path) {
            return Ok(Self { dest: Dest::Stdout, buf: Vec::new(), spill: None });
        }
        if is_null_device(path) {
            return Ok(Self { dest: Dest::Discard, buf: Vec::new(), spill: None });
        }
        check_destination(path, inputs)?;
        if fs::metadata(path).is_ok_and(|m| !m.is_file()) {
            return Err(OutputError::WrongKind { path: path.to_path_buf(), wanted: "regular file" });
        }
        let parent = parent_of(path);
        directory_or_absent(&parent)?;
        fs::create_dir_all(&parent).map_err(io_err("cannot create", &parent))?;
        remove_stale_temporaries(path);
        // Prove now that the directory takes a new file, not after the work.
        let probe = Self::temporary(path)?;
        File::create_new(&probe).map_err(io_err("cannot create a temporary file", &probe))?;
        fs::remove_file(&probe).map_err(io_err("cannot remove", &probe))?;
        Ok(Self { dest: Dest::File(path.to_path_buf()), buf: Vec::new(), spill: None })
    }

    /// `.<name>.tmp.<pid>.<ns>` beside `path`: pid and clock, so a file left
    /// by a killed run never blocks a new one.
    fn temporary(path: &Path) -> Result<PathBuf, OutputError> {
        let nanos = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_nanos());
        sibling(path, &format!("tmp.{}.{nanos}", std::process::id()))
    }

    /// Whether the contents go to standard output.
    pub fn is_stdout(&self) -> bool {
        self.dest == Dest::Stdout
    }

    /// Write the contents to a temporary file beside the destination, sync
    /// it and rename it into place (or write them to standard output, or
    /// discard them).
    pub fn commit(mut self) -> Result<(), OutputError> {
        let path = match &self.dest {
            Dest::Discard => return Ok(()),
            Dest::Stdout => {
                let mut out = io::stdout().lock();
                return out
                    .write_all(&self.buf)
                    .and_then(|()| out.flush())
                    .map_err(io_err("cannot write to", Path::new("standard output")));
            }
            Dest::File(p) => p.clone(),
        };
        let path = &path;
        let (tmp, written) = match self.spill.take() {
            Some((tmp, w)) => {
                let done = w
                    .into_inner()
                    .map_err(|e| io_err("cannot write", &tmp)(e.into_error()))
                    .and_then(|f| f.sync_all().map_err(io_err("cannot write", &tmp)));
                (tmp, done)
            }
            None => {
                let tmp = Self::temporary(path)?;
                let done = (|| {
                    let mut f = File::create_new(&tmp).map_err(io_err("cannot create a temporary file", &tmp))?;
                    f.write_all(&self.buf).map_err(io_err("cannot write", &tmp))?;
                    f.sync_all().map_err(io_err("cannot write", &tmp))
                })();
                (tmp, done)
            }
        };
        let moved = written.and_then(|()| fs::rename(&tmp, path).map_err(io_err("cannot move into place", path)));
        if moved.is_err() {
            let _ = fs::remove_file(&tmp);
        }
        moved
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        if let Some((_, w)) = self.spill.as_mut() {
            return w.write(buf);
        }
        match &self.dest {
            Dest::Discard => {}
            Dest::File(path) if self.buf.len() + buf.len() > SPILL_BYTES => {
                let tmp = Self::temporary(path).map_err(io::Error::other)?;
                let mut w = io::BufWriter::new(File::create_new(&tmp)?);
                let spilled = w.write_all(&self.buf).and_then(|()| w.write_all(buf));
                self.spill = Some((tmp, w));
                spilled?;
                self.buf = Vec::new();
            }
            _ => self.buf.extend_from_slice(buf),
        }
        Ok(buf.len())
    }

    fn flush(&mut self) -> io::Result<()> {
        Ok(())
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        // Not committed: the spilled temporary file goes, the old file stays.
        if let Some((tmp, w)) = self.spill.take() {
            drop(w);
            let _ = fs::remove_file(tmp);
        }
    }
}

/// Replace the file `dir/<file.name>` atomically with `file`'s bytes.
pub fn write_file(dir: &Path, file: &ReportFile, inputs: &[&Path]) -> Result<(), OutputError> {
    let mut f = AtomicFile::create(&dir.join(&file.name), inputs)?;
    f.write_all(&file.bytes).map_err(io_err("cannot write", &dir.join(&file.name)))?;
    f.commit()
}

//! What every command shares at the terminal: printing (a closed pipe ends
//! quietly, long numbers read short), the command line as typed, progress
//! bars, the thread pool, and the size-capped reading of untrusted files.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result, bail};
use quadstep::output::AtomicFile;

/// The most worker threads a study may ask for: far more than any machine
/// this runs on has cores, few enough that thread stacks cannot exhaust memory.
pub const MAX_THREADS: usize = 256;

/// The largest shard result file read (bytes): a shard of the largest study
/// allowed (10^7 runs) is well below this.
pub const MAX_SHARD_BYTES: u64 = 4 << 30;

/// Print one line. A closed pipe (`| head`) ends the output quietly; any
/// other failure (a full disk behind `> out.json`) is an error, so the
/// command exits 1 instead of reporting success with its output lost.
pub fn say_line(args: std::fmt::Arguments) -> Result<()> {
    let line = short_numbers(&args.to_string());
    let written = if MESSAGES_TO_STDERR.load(std::sync::atomic::Ordering::Relaxed) {
        let mut out = std::io::stderr().lock();
        out.write_all(line.as_bytes()).and_then(|()| out.write_all(b"\n"))
    } else {
        let mut out = std::io::stdout().lock();
        out.write_all(line.as_bytes()).and_then(|()| out.write_all(b"\n"))
    };
    match written {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to standard output"),
        _ => Ok(()),
    }
}

/// A robustness as the tables print it: six decimals, in exponent form
/// outside 1e-4..1e9 (so `always tilt < 1e308` does not print 309 digits).
pub fn robustness_text(r: f64) -> String {
    let a = r.abs();
    if r == 0.0 || !r.is_finite() || (1e-4..1e9).contains(&a) { format!("{r:.6}") } else { format!("{r:.6e}") }
}

/// `text` with every decimal number longer than 24 characters (a float
/// printed without an exponent: `1e300` as 301 digits, `5e-324` as 326)
/// written as [`quadstep::units::readable`] writes it. The safety net under
/// every message: a value a user gives, however extreme, reads short.
pub fn short_numbers(text: &str) -> String {
    let b = text.as_bytes();
    let mut out = String::with_capacity(text.len());
    let mut i = 0;
    while i < b.len() {
        let starts = b[i].is_ascii_digit() && (i == 0 || !(b[i - 1].is_ascii_alphanumeric() || b[i - 1] == b'.'));
        if starts {
            let mut j = i;
            while j < b.len() && (b[j].is_ascii_digit() || b[j] == b'.') {
                j += 1;
            }
            let num = &text[i..j];
            if j - i > 24
                && let Ok(x) = num.parse::<f64>()
            {
                out.push_str(&quadstep::units::readable(x));
            } else {
                out.push_str(num);
            }
            i = j;
        } else {
            let c = text[i..].chars().next().unwrap_or(' ');
            out.push(c);
            i += c.len_utf8();
        }
    }
    out
}

/// Set when an output goes to standard output (`--out -`): the messages go
/// to standard error instead, so the output stays clean.
pub static MESSAGES_TO_STDERR: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Check an output file against the command's inputs and start it
/// ([`AtomicFile::create`]); `-` is standard output (the messages then go
/// to standard error), `/dev/null` discards.
pub fn open_output(path: &Path, inputs: &[&Path]) -> Result<AtomicFile> {
    let f = AtomicFile::create(path, inputs)?;
    if f.is_stdout() {
        MESSAGES_TO_STDERR.store(true, std::sync::atomic::Ordering::Relaxed);
    }
    Ok(f)
}

/// `println!` through [`say_line`]; returns from the enclosing function on error.
macro_rules! say {
    ($($arg:tt)*) => {
        $crate::console::say_line(format_args!($($arg)*))?
    };
}

/// The command line this process was run with, each argument quoted for a
/// POSIX shell where it needs it, so it can be pasted to run again.
pub fn command_line() -> String {
    let quote = |a: String| {
        let plain = !a.is_empty() && a.chars().all(|c| c.is_ascii_alphanumeric() || "_./:=,+-@%".contains(c));
        if plain { a } else { format!("'{}'", a.replace('\'', "'\\''")) }
    };
    let args: Vec<String> = std::env::args().skip(1).map(quote).collect();
    format!("quadstep {}", args.join(" "))
}

pub fn progress_bar(quiet: bool, total: u64, template: &str) -> indicatif::ProgressBar {
    let bar = if quiet { indicatif::ProgressBar::hidden() } else { indicatif::ProgressBar::new(total) };
    bar.set_style(
        indicatif::ProgressStyle::with_template(template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    bar
}

/// The thread pool of a study command.
pub fn start_threads(threads: Option<usize>) -> Result<()> {
    if let Some(t) = threads {
        if !(1..=MAX_THREADS).contains(&t) {
            bail!("--threads = {t} is not allowed: 1 to {MAX_THREADS} (more threads than cores only adds stacks)");
        }
        rayon::ThreadPoolBuilder::new().num_threads(t).build_global().context("starting the thread pool")?;
    }
    Ok(())
}

/// A study's [`quadstep::study::Progress`] as progress bars: one bar per
/// stage, with the stage's name as its prefix (hidden with `--quiet`).
pub struct Bars {
    quiet: bool,
    template: &'static str,
    bar: std::sync::Mutex<indicatif::ProgressBar>,
}

impl Bars {
    /// Bars drawn with `template` (an indicatif template; a stage of unknown
    /// length is drawn as a count with its elapsed time).
    pub fn new(quiet: bool, template: &'static str) -> Self {
        Bars { quiet, template, bar: std::sync::Mutex::new(indicatif::ProgressBar::hidden()) }
    }

    /// Clear the last bar.
    pub fn finish(&self) {
        if let Ok(b) = self.bar.lock() {
            b.finish_and_clear();
        }
    }
}

impl quadstep::study::Progress for Bars {
    fn stage(&self, name: &str, steps: u64) {
        let template = if steps == 0 { "{prefix:>10} {pos} runs {elapsed_precise}" } else { self.template };
        let next = progress_bar(self.quiet, steps, template);
        next.set_prefix(name.to_string());
        if let Ok(mut b) = self.bar.lock() {
            b.finish_and_clear();
            *b = next;
        }
    }

    fn step(&self) {
        if let Ok(b) = self.bar.lock() {
            b.inc(1);
        }
    }
}

/// The text of the untrusted file `f` (a shard result: `what`), refused
/// beyond [`MAX_SHARD_BYTES`] before it is all read.
pub fn read_capped(f: &Path, what: &str) -> Result<String> {
    use std::io::Read as _;
    let file = std::fs::File::open(f).with_context(|| format!("cannot read {}", f.display()))?;
    let mut text = String::new();
    file.take(MAX_SHARD_BYTES + 1).read_to_string(&mut text).with_context(|| format!("cannot read {}", f.display()))?;
    if text.len() as u64 > MAX_SHARD_BYTES {
        bail!("{} is larger than {MAX_SHARD_BYTES} bytes: not {what}", f.display());
    }
    Ok(text)
}

/// Print `text` (`what`, a built-in file), or write it to a new file at
/// `out` (`-` prints; an existing file is not overwritten).
pub fn print_or_create(text: &str, what: &str, out: Option<&Path>) -> Result<()> {
    match out {
        None => match std::io::stdout().write_all(text.as_bytes()) {
            Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
                return Err(e).context("writing to standard output");
            }
            _ => {}
        },
        Some(p) if quadstep::output::is_stdout(p) => return print_or_create(text, what, None),
        Some(p) if quadstep::output::is_null_device(p) => {}
        Some(p) => {
            if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir)
                    .with_context(|| format!("cannot create the directory {}", dir.display()))?;
            }
            let mut f = std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(p)
                .with_context(|| format!("cannot create {} (an existing file is not overwritten)", p.display()))?;
            f.write_all(text.as_bytes()).with_context(|| format!("writing {}", p.display()))?;
            say!("wrote {what} to {}", p.display());
        }
    }
    Ok(())
}

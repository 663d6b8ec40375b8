//! The Python package (bindings/python) installs with pip from the repository
//! and passes its pytest suite.
//!
//! The test makes its own virtual environment in target/python-venv (numpy,
//! pytest and maturin from PyPI, bindings/python/requirements-test.txt), runs
//! `pip install ./bindings/python` in it (maturin builds the extension with
//! cargo into target/python-build, its own target directory, so this inner
//! cargo never waits on the outer one's lock), then runs
//! `python -m pytest bindings/python/tests`. It needs python3 with venv and
//! access to PyPI (or a local wheel index pip is configured for).

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn run(what: &str, cmd: &mut Command) -> Output {
    let out = cmd.output().unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    assert!(
        out.status.success(),
        "{what} failed ({}):\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn venv() -> PathBuf {
    let venv = root().join("target").join("python-venv");
    if !venv.join("bin").join("python").exists() {
        let python = std::env::var("PYTHON").unwrap_or_else(|_| "python3".into());
        run("creating the virtual environment", Command::new(python).args(["-m", "venv"]).arg(&venv));
    }
    venv
}

#[test]
fn pip_installs_the_package_and_its_tests_pass() {
    let venv = venv();
    let bin = venv.join("bin");
    let python = bin.join("python");
    let path = format!("{}:{}", bin.display(), std::env::var("PATH").unwrap_or_default());
    run(
        "installing the test requirements",
        Command::new(&python)
            .args(["-m", "pip", "install", "-q", "-r"])
            .arg(root().join("bindings/python/requirements-test.txt")),
    );
    run(
        "pip install ./bindings/python",
        Command::new(&python)
            .args(["-m", "pip", "install", "-q", "--no-build-isolation", "--force-reinstall", "--no-deps"])
            .arg(root().join("bindings/python"))
            .env("PATH", &path)
            .env("CARGO_TARGET_DIR", root().join("target").join("python-build")),
    );
    let out = run(
        "pytest bindings/python/tests",
        Command::new(&python)
            .args(["-m", "pytest", "-q", "-p", "no:cacheprovider"])
            .arg(root().join("bindings/python/tests"))
            .current_dir(std::env::temp_dir()),
    );
    let text = String::from_utf8_lossy(&out.stdout);
    // The suite really ran: pytest's summary names the tests that passed.
    assert!(text.contains(" passed"), "pytest ran no test:\n{text}");
    assert!(!text.contains("skipped"), "a Python test was skipped:\n{text}");
}

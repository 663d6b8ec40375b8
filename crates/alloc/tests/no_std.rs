//! The crate builds for a bare-metal target without std (an ARM Cortex-M4F,
//! `thumbv7em-none-eabihf`, what PX4 and Crazyflie boards run): no std, no
//! heap. The target's core library is added with rustup if missing (.ci/run
//! adds it too); the inner cargo uses its own target directory.

use std::path::Path;
use std::process::Command;

const TARGET: &str = "thumbv7em-none-eabihf";

#[test]
fn builds_for_a_bare_metal_target() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let installed = Command::new("rustup").args(["target", "list", "--installed"]).output();
    if !installed.is_ok_and(|o| String::from_utf8_lossy(&o.stdout).lines().any(|l| l == TARGET)) {
        let add = Command::new("rustup").args(["target", "add", TARGET]).output().expect("rustup runs");
        assert!(add.status.success(), "rustup target add {TARGET}: {}", String::from_utf8_lossy(&add.stderr));
    }
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(&cargo)
        .args(["build", "--release", "--lib", "--target", TARGET, "--manifest-path"])
        .arg(root.join("Cargo.toml"))
        .arg("--target-dir")
        .arg(root.join("../../target/no-std"))
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cargo}: {e}"));
    assert!(out.status.success(), "building for {TARGET} failed:\n{}", String::from_utf8_lossy(&out.stderr));
}

//! The generated code checked into `src/generated/` must equal a fresh
//! derivation. On failure, rerun `cargo run -p proofs --release`.

#[test]
fn checked_in_code_matches_a_fresh_derivation() {
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    for (path, fresh) in proofs::generate::files() {
        let on_disk = std::fs::read_to_string(root.join(path)).unwrap_or_default();
        assert!(
            on_disk == fresh,
            "{path} differs from a fresh derivation: run `cargo run -p proofs --release` and commit the result"
        );
    }
}

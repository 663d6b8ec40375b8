//! The generated code checked into `src/control/laws/generated/` must equal a fresh
//! derivation. On failure, rerun `cargo run -p proofs --release`.

/// One test function on purpose: unlicensed Symbolica allows one thread per
/// user and aborts the process when two test threads use it at once.
#[test]
fn generated_code_derivation_verdicts_and_report() {
    checked_in_code_matches_a_fresh_derivation();
    derivation_verdicts_and_report();
}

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

/// The derivation's verdicts, re-derived in CI: the printed eq. 27 and the
/// stability claim of eq. 33 fail in general and hold at q_d = +-identity;
/// the corrected law's identities hold. And reports/derivation.md is the
/// page a fresh derivation writes.
fn derivation_verdicts_and_report() {
    use proofs::all_steps;
    use proofs::steps::{Ctx, Status};
    let steps = all_steps(&Ctx::new());
    let status = |id: &str| &steps.iter().find(|s| s.id == id).unwrap_or_else(|| panic!("no step {id}")).status;
    for id in ["H1", "H2", "H3", "H4", "H5", "H6", "H7", "H8", "E26", "E27t", "E27n", "E29", "E30", "E32", "E33i", "F1"]
    {
        assert!(matches!(status(id), Status::Holds), "{id} should hold: {:?}", status(id));
    }
    for id in ["E27a", "U1", "E27b", "E30t", "E33"] {
        assert!(matches!(status(id), Status::HoldsUnder { .. }), "{id} should fail in general: {:?}", status(id));
    }
    for id in ["C1", "C2", "C3", "C4", "C5", "C6", "C7"] {
        assert!(matches!(status(id), Status::Holds), "corrected-law step {id} should hold");
    }
    for id in ["L1", "L2", "L3", "L4", "T1", "T2", "T3", "T4", "T5", "T6", "T7", "T8", "T9"] {
        assert!(matches!(status(id), Status::Holds), "step {id} should hold: {:?}", status(id));
    }
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let on_disk = std::fs::read_to_string(root.join("reports/derivation.md")).unwrap_or_default();
    assert!(
        on_disk == proofs::report::markdown(&steps),
        "reports/derivation.md differs from a fresh derivation: run `cargo run -p proofs --release`"
    );
}

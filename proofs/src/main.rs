//! `cargo run -p proofs --release`: check section 4.2, write
//! `reports/derivation.md` and the generated code in `src/control/laws/generated/`.

use std::path::PathBuf;

fn main() -> std::process::ExitCode {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let start = std::time::Instant::now();
    // The code first, then the steps: Symbolica orders a sum's terms by when
    // each symbol was first made, so the two must run in the order the check
    // in tests/generated_up_to_date.rs runs them, or the text differs.
    let files = proofs::generate::files();
    let steps = proofs::all_steps(&proofs::steps::Ctx::new());
    for s in &steps {
        let st = match &s.status {
            proofs::steps::Status::Holds => "holds".to_string(),
            proofs::steps::Status::HoldsUnder { condition, terms, .. } => {
                format!("fails in general ({terms} terms); holds when {condition}")
            }
            proofs::steps::Status::Fails { terms, .. } => format!("FAILS ({terms} terms)"),
        };
        eprintln!("{:>5}  eq. {:<16} {st}", s.id, s.equation);
    }
    let mut ok = true;
    for (path, text) in
        files.into_iter().chain(std::iter::once(("reports/derivation.md", proofs::report::markdown(&steps))))
    {
        let p = root.join(path);
        if let Some(d) = p.parent()
            && let Err(e) = std::fs::create_dir_all(d)
        {
            eprintln!("error: cannot create {}: {e}", d.display());
            ok = false;
            continue;
        }
        match std::fs::write(&p, text) {
            Ok(()) => eprintln!("wrote {path}"),
            Err(e) => {
                eprintln!("error: cannot write {}: {e}", p.display());
                ok = false;
            }
        }
    }
    eprintln!("done in {:.1} s", start.elapsed().as_secs_f64());
    if ok { std::process::ExitCode::SUCCESS } else { std::process::ExitCode::FAILURE }
}

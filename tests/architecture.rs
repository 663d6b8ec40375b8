//! The house's one-way dependencies: the model (quat, plant, control,
//! allocation, sim) imports nothing from the configuration layer (params),
//! the studies or the reports; studies never import reports. A line that
//! names one of those modules through `crate::`, `super::` or `quadstep::`
//! fails this test with the file and line.

use std::path::{Path, PathBuf};

fn rust_files(p: &Path, out: &mut Vec<PathBuf>) {
    if p.is_file() {
        out.push(p.to_path_buf());
    } else if let Ok(dir) = std::fs::read_dir(p) {
        for e in dir.flatten() {
            rust_files(&e.path(), out);
        }
    }
}

/// Every `(file, line number, line)` under `layers` that mentions `crate::<m>` for a module `m` in `forbidden`.
fn imports(layers: &[&str], forbidden: &[&str]) -> Vec<String> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut files = Vec::new();
    for l in layers {
        rust_files(&src.join(l), &mut files);
    }
    assert!(!files.is_empty(), "no files under {layers:?}");
    let mut bad = Vec::new();
    for f in files {
        let text = std::fs::read_to_string(&f).unwrap();
        for (i, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or("");
            for m in forbidden {
                let hits = [format!("crate::{m}"), format!("super::{m}"), format!("quadstep::{m}")];
                // `use crate::{a, params, ...}` groups too.
                let grouped = code.contains("crate::{") && code.split(['{', ',', '}', ' ']).any(|w| w == *m);
                if hits.iter().any(|h| code.contains(h.as_str())) || grouped {
                    bad.push(format!("{}:{}: {}", f.display(), i + 1, line.trim()));
                }
            }
        }
    }
    bad
}

#[test]
fn the_model_knows_nothing_of_the_file_format_studies_or_reports() {
    let bad = imports(&["quat.rs", "plant", "control", "allocation", "sim"], &["params", "study", "report", "output"]);
    assert!(bad.is_empty(), "the model imports a layer above it:\n{}", bad.join("\n"));
}

#[test]
fn studies_never_import_reports() {
    let bad = imports(&["study"], &["report", "output"]);
    assert!(bad.is_empty(), "a study imports a report or writes files:\n{}", bad.join("\n"));
}

#[test]
fn reports_render_and_never_write() {
    let bad = imports(&["report"], &["output"]);
    assert!(bad.is_empty(), "a report imports the output layer:\n{}", bad.join("\n"));
}

#[test]
fn the_check_sees_an_import() {
    // The checker itself must be able to fail: params does import the model.
    assert!(!imports(&["params"], &["allocation"]).is_empty());
}

//! Every class of bad configuration is refused with an error naming the
//! field, the value and what is allowed.

use quadstep::params::{PAPER_TOML, Scenario};

/// The paper's file with the first line starting with `prefix` replaced.
fn with(prefix: &str, line: &str) -> String {
    let mut done = false;
    let out: Vec<String> = PAPER_TOML
        .lines()
        .map(|l| {
            if !done && l.trim_start().starts_with(prefix) {
                done = true;
                line.to_string()
            } else {
                l.to_string()
            }
        })
        .collect();
    assert!(done, "no line starts with {prefix}");
    out.join("\n")
}

fn refused(text: &str, expect: &[&str]) {
    let e = Scenario::from_toml_str(text, "test.toml").expect_err("must be refused").to_string();
    for x in expect {
        assert!(e.contains(x), "error {e:?} should mention {x:?}");
    }
}

#[test]
fn the_paper_file_is_valid() {
    let sc = Scenario::from_toml_str(PAPER_TOML, "paper.toml").unwrap();
    assert_eq!(sc.mission().speeds, vec![0.5, 1.0, 2.0]);
    assert_eq!(sc.monte_carlo().runs, 100);
    assert!((sc.vehicle().speed_max - 7000.0 * std::f64::consts::PI / 30.0).abs() < 1e-9);
}

#[test]
fn non_positive_physical_values() {
    refused(&with("mass", "mass = -1.2"), &["vehicle.mass", "-1.2", "> 0"]);
    refused(&with("mass", "mass = 0.0"), &["vehicle.mass"]);
    refused(&with("arm_length", "arm_length = 0"), &["vehicle.arm_length"]);
    refused(&with("k_f", "k_f = -1e-5"), &["vehicle.k_f"]);
    refused(&with("tau_m", "tau_m = -0.02"), &["rotors.tau_m", ">= 0"]);
    refused(&with("k_m", "k_m = 0.0"), &["rotors.k_m"]);
    refused(&with("control_rate_hz", "control_rate_hz = 0.0"), &["simulation.control_rate_hz"]);
    refused(&with("k5", "k5 = -12.0"), &["attitude_control.k5"]);
    refused(&with("k6", "k6 = 0.0"), &["attitude_control.k6"]);
    refused(&with("k1", "k1 = -60.0"), &["position_control.k1"]);
}

#[test]
fn non_finite_values() {
    refused(&with("mass", "mass = nan"), &["vehicle.mass", "NaN"]);
    refused(&with("k5", "k5 = inf"), &["attitude_control.k5"]);
    refused(&with("psi_deg", "psi_deg = nan"), &["position_control.psi_deg"]);
}

#[test]
fn inertia_must_be_positive_definite() {
    refused(&with("xx", "xx = -22.595e-3"), &["vehicle.inertia.xx"]);
    // Products of inertia large enough to make the tensor indefinite.
    let text = with("xy", "xy = 30.0e-3");
    refused(&text, &["vehicle.inertia", "positive definite"]);
    // Moments violating the triangle inequality (no rigid body has them).
    refused(&with("zz", "zz = 60.0e-3"), &["vehicle.inertia", "triangle"]);
}

#[test]
fn limits_must_be_ordered() {
    refused(&with("f_min", "f_min = 25.0"), &["position_control.f_min", "less than position_control.f_max"]);
    refused(&with("phi_max_deg", "phi_max_deg = 90.0"), &["position_control.phi_max_deg", "(0, 90)"]);
    refused(&with("phi_max_deg", "phi_max_deg = 0.0"), &["position_control.phi_max_deg"]);
    refused(&with("min_speed_rpm", "min_speed_rpm = 8000.0"), &["rotors.min_speed_rpm", "less than"]);
    refused(&with("max_speed_rpm", "max_speed_rpm = -1.0"), &["rotors.max_speed_rpm"]);
    refused(&with("relative", "relative = 0.7"), &["model_error.relative", "[0, 0.5)"]);
}

#[test]
fn unknown_keys_and_wrong_types_are_refused() {
    refused(&with("mass", "mass = 1.2\nmas = 3.0"), &["mas"]);
    refused(&with("law", "law = \"fancy\""), &["fancy"]);
    refused(&with("allocator", "allocator = \"magic\""), &["magic"]);
    refused(&with("mass", "mass = \"heavy\""), &["mass"]);
    refused(&with("layout", "layout = \"hex\""), &["hex"]);
}

#[test]
fn mission_and_study_values() {
    refused(&with("speeds", "speeds = []"), &["mission.speeds"]);
    refused(&with("speeds", "speeds = [1.0, -2.0]"), &["mission.speeds[1]"]);
    refused(&with("waypoints", "waypoints = [[0.0, 0.0, 0.0]]"), &["mission.waypoints"]);
    refused(&with("runs", "runs = 0"), &["monte_carlo.runs"]);
    refused(&with("bin_width", "bin_width = 0.0"), &["monte_carlo.bin_width"]);
    refused(&with("plant_rate_hz", "plant_rate_hz = 1500.0"), &["simulation.plant_rate_hz"]);
}

#[test]
fn missing_file_names_the_path() {
    let e = Scenario::from_file("/nonexistent/quadstep.toml").unwrap_err().to_string();
    assert!(e.contains("/nonexistent/quadstep.toml"), "{e}");
}

const HEX: &str = r#"
[[vehicle.rotor]]
position = [0.3, 0.0, 0.0]
spin = "cw"
[[vehicle.rotor]]
position = [0.15, 0.26, 0.0]
spin = "ccw"
[[vehicle.rotor]]
position = [-0.15, 0.26, 0.0]
spin = "cw"
[[vehicle.rotor]]
position = [-0.3, 0.0, 0.0]
spin = "ccw"
[[vehicle.rotor]]
position = [-0.15, -0.26, 0.0]
spin = "cw"
[[vehicle.rotor]]
position = [0.15, -0.26, 0.0]
spin = "ccw"
k_f = 1.6e-5
"#;

/// The paper's file with `layout` replaced and rotor tables appended to [vehicle].
fn custom(layout: &str, rotors: &str) -> String {
    let text = with("layout", &format!("layout = \"{layout}\""));
    // [[vehicle.rotor]] tables must follow the [vehicle] keys: insert them before [vehicle.inertia].
    text.replacen("[vehicle.inertia]", &format!("{rotors}\n[vehicle.inertia]"), 1)
}

#[test]
fn custom_layouts() {
    let sc = Scenario::from_toml_str(&custom("custom", HEX), "hex.toml").expect("a hexarotor is valid");
    assert_eq!(sc.vehicle().geometry.len(), 6);
    assert_eq!(sc.vehicle().geometry.rotors()[5].k_f, 1.6e-5);
    // It flies: one second of hover with the paper's controllers.
    let mut sim = sc.run_builder(1.0).unwrap().seed(3).steps(1000).build().unwrap();
    sim.run(|_| {}).unwrap();
    // All rotors on a line: no roll authority, refused with the singular value.
    let line = HEX.replace("0.26", "0.0").replace("-0.0", "0.0");
    refused(&custom("custom", &line), &["vehicle", "degenerate"]);
    refused(&custom("custom", ""), &["vehicle.rotor", "4 to 8"]);
    refused(&custom("plus", HEX), &["vehicle.rotor", "only with"]);
    refused(&custom("custom", &HEX.replace("spin = \"cw\"", "spin = \"left\"")), &["left"]);
}

/// The built-in scenario is configs/paper.toml: the same text and the same
/// validated scenario (only the origin differs).
#[test]
fn the_built_in_scenario_is_configs_paper_toml() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/configs/paper.toml");
    assert_eq!(PAPER_TOML, std::fs::read_to_string(path).unwrap());
    let file = Scenario::from_file(path).unwrap();
    let built_in = Scenario::paper();
    assert_eq!(file.source(), built_in.source());
    assert_eq!(file.config_hash(), built_in.config_hash());
    assert_eq!(file.vehicle(), built_in.vehicle());
    assert_eq!(built_in.origin(), quadstep::params::PAPER_ORIGIN);
}

/// An override is validated like the file: refused with the field's name
/// when out of range, and, when accepted, the recorded source and hash are
/// those of a file that says the same.
#[test]
fn overrides_are_validated_and_recorded() {
    use quadstep::control::LawKind;
    use quadstep::params::Override;
    let sc = Scenario::paper();
    for (o, field) in [
        (Override::K5(-1.0), "attitude_control.k5"),
        (Override::K6(f64::NAN), "attitude_control.k6"),
        (Override::TauM(2.0), "rotors.tau_m"),
        (Override::PsiDeg(f64::INFINITY), "position_control.psi_deg"),
        (Override::Runs(0), "monte_carlo.runs"),
    ] {
        let e = sc.with(&[o]).expect_err("out of range").to_string();
        assert!(e.contains(field), "{o}: {e}");
    }
    let changed = sc.with(&[Override::Law(LawKind::Corrected), Override::K5(20.0)]).unwrap();
    assert_eq!(changed.attitude().law, LawKind::Corrected);
    assert_eq!(changed.attitude().k5, 20.0);
    let text = with("law = ", "law = \"corrected\"").replace("k5 = 12.0", "k5 = 20.0");
    let same = Scenario::from_toml_str(&text, "edited.toml").unwrap();
    assert_eq!(changed.config_hash(), same.config_hash());
    assert_ne!(changed.config_hash(), sc.config_hash());
    assert!(changed.origin().contains("attitude_control.k5 = 20"), "{}", changed.origin());
    // The original is untouched.
    assert_eq!(sc.attitude().k5, 12.0);
}

#[test]
fn an_oversized_file_is_refused_before_parsing() {
    let dir = std::env::temp_dir().join(format!("quadstep-big-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let big = dir.join("big.toml");
    let mut text = PAPER_TOML.to_string();
    text.push_str(&"# padding\n".repeat(120_000));
    std::fs::write(&big, text).unwrap();
    let e = Scenario::from_file(&big).unwrap_err().to_string();
    assert!(e.contains("larger than 1048576 bytes"), "{e}");
    std::fs::remove_dir_all(&dir).ok();
}

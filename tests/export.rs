//! `quadstep export` (issue 33): the exported C controller (position loop,
//! law and allocator), compiled with the machine's C compiler, flies
//! quadstep's plant in the loop (software in the loop) and is compared with
//! the Rust code on the same runs: in double the trajectories agree to 1e-9
//! (they are equal), in float the peak Phi is within 0.1 deg and P5 is
//! reached, on the paper's mission at every speed, on the min-snap mission
//! with feed-forward, and on points of specs/paper.toml's space. The
//! allocator alone equals the Rust solver on 20,000 demands. The
//! committed example export is what a fresh export writes, and bad input is
//! refused before anything is written.
//!
//! The exported code runs in its own process (tests/c/sil.c, one control
//! step per line on a pipe, numbers printed with 17 digits so they read back
//! exactly): the crate forbids unsafe code, so the loop is closed across a
//! process boundary rather than through a foreign-function call.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, ChildStdout, Command, Stdio};

use nalgebra::Vector3;
use quadstep::allocation::{
    AllocStatus, Allocate, Allocation, AllocationError, Allocator, Axes, QpData, RateAllocation, RotorVector,
    TorqueBounds, Wrench,
};
use quadstep::control::{
    AttitudeCommand, AttitudeController, AttitudeInput, LawKind, PositionCommand, PositionControl, PositionInput,
};
use quadstep::export::{Language, export};
use quadstep::params::{Override, Scenario};
use quadstep::quat::Quat;
use quadstep::sim::{ReferenceKind, Sample};
use quadstep::spec::{Dim, PAPER_SPEC, SpecSet};
use quadstep::study::verify::Problem;

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn quadstep() -> Command {
    Command::new(env!("CARGO_BIN_EXE_quadstep"))
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("quadstep-export-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    d
}

/// Export `law` of `sc` into `dir` and compile the SIL harness over it in `real`.
fn harness(sc: &Scenario, law: LawKind, real: &str, dir: &Path) -> PathBuf {
    harness_with(sc, law, real, dir, &[])
}

/// [`harness`] with more C compiler flags (the allocator's test hooks).
fn harness_with(sc: &Scenario, law: LawKind, real: &str, dir: &Path, flags: &[&str]) -> PathBuf {
    std::fs::create_dir_all(dir).unwrap();
    for f in export(sc, law, Language::C, "test").unwrap() {
        std::fs::write(dir.join(&f.name), &f.bytes).unwrap();
    }
    let id = law.name().replace('-', "_");
    let mut flags: Vec<&str> = flags.to_vec();
    flags.extend_from_slice(match law {
        LawKind::LagAware => &["-DQS_LAG_AWARE"][..],
        LawKind::Se3 => &["-DQS_GAIN_A=k_r", "-DQS_GAIN_B=k_w"],
        LawKind::Px4 => &["-DQS_STATEFUL"],
        LawKind::Indi => &["-DQS_STATEFUL", "-DQS_INDI"],
        _ => &[],
    });
    let tag: String = flags.iter().map(|f| f.trim_start_matches("-D").to_lowercase()).collect::<Vec<_>>().join("-");
    let exe = dir.join(format!("sil-{id}-{real}{}{tag}", if tag.is_empty() { "" } else { "-" }));
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let mut cmd = Command::new(&cc);
    cmd.args(["-std=c99", "-O2", "-ffp-contract=off", "-Wall", "-Wextra", "-Werror", "-pedantic"])
        .arg(format!("-DQS_LAW=qs_{id}"))
        .arg(format!("-DQS_LAW_HEADER=\"quadstep_{id}.h\""))
        .arg(format!("-DQS_PARAMS_INIT=QS_{}_PARAMS_INIT", id.to_uppercase()))
        .arg(format!("-DQS_POSITION_PARAMS_INIT=QS_{}_POSITION_PARAMS_INIT", id.to_uppercase()))
        .args(&flags)
        .arg("-I")
        .arg(dir);
    if real == "float" {
        cmd.args(["-DQS_REAL=float", "-Wdouble-promotion"]);
    }
    let out = cmd
        .arg(root().join("tests/c/sil.c"))
        .arg(dir.join(format!("quadstep_{id}.c")))
        .arg("-lm")
        .arg("-o")
        .arg(&exe)
        .output()
        .unwrap_or_else(|e| panic!("cannot run the C compiler {cc}: {e}"));
    assert!(out.status.success(), "C build ({real}) failed:\n{}", String::from_utf8_lossy(&out.stderr));
    exe
}

/// An exported controller in its own process (tests/c/sil.c).
struct Harness {
    child: Child,
    stdin: ChildStdin,
    stdout: BufReader<ChildStdout>,
    /// The export's own parameters, as its PARAMS_INIT gives them.
    init: Vec<f64>,
    line: String,
}

fn numbers(line: &str) -> Vec<f64> {
    line.split_whitespace().map(|x| x.parse().unwrap_or_else(|_| panic!("not a number: {x}"))).collect()
}

impl Harness {
    /// Start `exe` in `mode` and give it `params` to fly with.
    fn start(exe: &Path, mode: &str, params: &[f64]) -> Self {
        let mut child = Command::new(exe)
            .arg(mode)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .spawn()
            .expect("the harness starts");
        let stdin = child.stdin.take().unwrap();
        let stdout = BufReader::new(child.stdout.take().unwrap());
        let mut h = Self { child, stdin, stdout, init: Vec::new(), line: String::new() };
        h.stdout.read_line(&mut h.line).unwrap();
        h.init = numbers(&h.line);
        h.send(params);
        h
    }

    fn send(&mut self, v: &[f64]) {
        let text: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
        writeln!(self.stdin, "{}", text.join(" ")).unwrap();
        self.stdin.flush().unwrap();
    }

    /// One step: `v` in, the answer out (its status checked to be QS_OK).
    fn ask(&mut self, v: &[f64]) -> Vec<f64> {
        self.send(v);
        self.line.clear();
        self.stdout.read_line(&mut self.line).unwrap();
        let a = numbers(&self.line);
        assert!(a.first() == Some(&0.0), "the exported code refused a step: status {:?} for {v:?}", a.first());
        a
    }
}

/// The calling thread pinned to one of its CPUs while this lives (its own
/// CPUs given back after). A harness started meanwhile inherits the pin, so
/// each pipe round trip of a SIL step stays on one CPU: across two CPUs every
/// round trip is a cross-CPU wake-up, and the C law's flights took 57.6 s
/// here against 15.7 s on one CPU (`taskset -c 0`). Without `taskset` or
/// /proc nothing is pinned and the flights are only slower.
struct OneCpu {
    tid: String,
    allowed: String,
}

impl OneCpu {
    fn pin() -> Option<Self> {
        static NEXT: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
        // "PID/task/TID" names this thread; its status lists the CPUs it may run on.
        let tid = std::fs::read_link("/proc/thread-self").ok()?.file_name()?.to_str()?.to_owned();
        let status = std::fs::read_to_string("/proc/thread-self/status").ok()?;
        let allowed = status.lines().find_map(|l| l.strip_prefix("Cpus_allowed_list:"))?.trim().to_owned();
        let mut cpus = Vec::new();
        for part in allowed.split(',') {
            let (a, b) = part.split_once('-').unwrap_or((part, part));
            cpus.extend(a.parse::<usize>().ok()?..=b.parse::<usize>().ok()?);
        }
        // Tests run side by side: each flight takes the next CPU in turn.
        let cpu = *cpus.get(NEXT.fetch_add(1, std::sync::atomic::Ordering::Relaxed) % cpus.len().max(1))?;
        let pinned = Command::new("taskset").arg("-pc").arg(cpu.to_string()).arg(&tid).output().ok()?;
        pinned.status.success().then_some(Self { tid, allowed })
    }
}

impl Drop for OneCpu {
    fn drop(&mut self) {
        let _ = Command::new("taskset").arg("-pc").arg(&self.allowed).arg(&self.tid).output();
    }
}

impl Drop for Harness {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// The law's parameters as the scenario gives them: k5, k6, J's entries.
fn law_params(sc: &Scenario) -> Vec<f64> {
    let g = sc.attitude().gains();
    let j = quadstep::control::laws::inertia_entries(&sc.vehicle().inertia);
    let head = if sc.attitude().law == LawKind::LagAware {
        vec![g.k5, g.k6, g.k7, g.gamma, sc.vehicle().tau_m, sc.sim().control_dt()]
    } else {
        vec![g.k5, g.k6]
    };
    head.into_iter().chain(j).collect()
}

/// The position loop's parameters as the simulator's PositionController
/// computes them from the scenario.
fn position_params(sc: &Scenario) -> Vec<f64> {
    let p = sc.position();
    let (s_max, c_max) = p.phi_max.sin_cos();
    let (s, c) = (0.5 * p.psi).sin_cos();
    let v = sc.vehicle();
    vec![p.k1, p.k2, p.k3, p.k4, p.f_min, p.f_max, s_max, c_max, 0.0, 0.0, s, c, v.mass, v.gravity]
}

/// The exported attitude law, as an attitude controller.
struct ExportedLaw {
    c: Harness,
    /// The lag-aware law's tau_m: it commands a torque rate.
    lag: Option<f64>,
    /// A law with memory (PX4, INDI): each step also sends its time.
    stateful: bool,
}

/// Whether `law`'s export keeps memory between steps (and flies its own parameters).
fn stateful(law: LawKind) -> bool {
    matches!(law, LawKind::Px4 | LawKind::Indi)
}

impl ExportedLaw {
    fn ask(&mut self, i: &AttitudeInput) -> Vec<f64> {
        let z = Vector3::zeros();
        let (has, w_d, w_d_dot) = match &i.rates {
            Some(r) => (1, r.w_d, r.w_d_dot),
            None => (0, z, z),
        };
        let mut v = if self.stateful { vec![i.t] } else { Vec::new() };
        v.push(has as f64);
        v.extend(i.q_b.iter().chain(i.w.iter()).chain(i.q_d.iter()).chain(w_d.iter()).chain(w_d_dot.iter()));
        if self.lag.is_some() || self.stateful {
            v.extend(i.rotor_speeds.iter().take(4));
        }
        self.c.ask(&v)
    }
}

impl AttitudeController for ExportedLaw {
    fn torque(&mut self, i: &AttitudeInput) -> Vector3<f64> {
        let a = self.ask(i);
        let k = if self.lag.is_some() { 4 } else { 1 };
        Vector3::new(a[k], a[k + 1], a[k + 2])
    }

    fn command(&mut self, i: &AttitudeInput) -> AttitudeCommand {
        let a = self.ask(i);
        match self.lag {
            None => {
                assert_eq!(a.len(), 4, "status and tau");
                AttitudeCommand::Torque(Vector3::new(a[1], a[2], a[3]))
            }
            Some(tau_m) => {
                assert_eq!(a.len(), 7, "status, nu and tau_des");
                AttitudeCommand::WrenchRate {
                    thrust: i.thrust,
                    torque_rate: Vector3::new(a[1], a[2], a[3]),
                    tau_m,
                    torque: Vector3::new(a[4], a[5], a[6]),
                }
            }
        }
    }
}

/// The exported position loop, as a position controller (it gives no
/// desired rates: a run with feed-forward flies the Rust position loop).
struct ExportedPosition(Harness);

impl PositionControl for ExportedPosition {
    fn command(&mut self, i: &PositionInput) -> PositionCommand {
        let v: Vec<f64> = i.r.iter().chain(i.v.iter()).chain(i.r_d.iter()).copied().collect();
        let a = self.0.ask(&v);
        assert_eq!(a.len(), 11, "status, f, n, q_d and the two flags");
        PositionCommand {
            f: a[1],
            n: Vector3::new(a[2], a[3], a[4]),
            q_d: Quat::new(a[5], a[6], a[7], a[8]),
            thrust_limited: a[9] != 0.0,
            tilt_limited: a[10] != 0.0,
        }
    }
}

/// The exported allocator (the vehicle's tables and the C solver), as the
/// simulator's allocator; the Rust one it wraps gives the problem data
/// (the mixer the simulator computes produced wrenches with).
struct ExportedAllocator {
    rust: Allocator,
    c: Harness,
    /// The rate allocator (the lag-aware export's).
    rate: Option<Harness>,
    fallbacks: u64,
}

/// An allocation as the C answered it: `status speeds[4] wrench[4] gave_way at_min at_max fell_back`.
fn allocation_of(a: &[f64], d: &Wrench) -> (Allocation, bool) {
    assert_eq!(a.len(), 13, "status, speeds, wrench and four flags");
    let mut speeds = RotorVector::zeros();
    for i in 0..4 {
        speeds[i] = a[1 + i];
    }
    let wrench = Wrench::new(a[5], a[6], a[7], a[8]);
    let bits = a[9] as u8;
    let axes = Axes { thrust: bits & 1 != 0, roll: bits & 2 != 0, pitch: bits & 4 != 0, yaw: bits & 8 != 0 };
    let (at_min, at_max) = (a[10] as u8, a[11] as u8);
    let status = if axes.none() { AllocStatus::Exact } else { AllocStatus::Saturated { axes } };
    let alloc = Allocation {
        speeds,
        u: speeds.component_mul(&speeds),
        demanded: *d,
        wrench,
        status,
        rotors_at_limit: at_min | at_max,
        rotors_at_min: at_min,
        rotors_at_max: at_max,
    };
    (alloc, a[12] != 0.0)
}

impl Allocate for ExportedAllocator {
    fn qp(&self) -> &QpData {
        self.rust.qp()
    }

    fn allocate(&mut self, d: &Wrench) -> Result<Allocation, AllocationError> {
        let (a, fell_back) = allocation_of(&self.c.ask(d.as_slice()), d);
        self.fallbacks += u64::from(fell_back);
        Ok(a)
    }

    fn allocate_rate(
        &mut self,
        rate: &Wrench,
        speeds: &RotorVector,
        tau_m: f64,
    ) -> Result<RateAllocation, AllocationError> {
        let c = self.rate.as_mut().expect("a torque-rate law flies the lag-aware export");
        let mut v: Vec<f64> = rate.iter().copied().collect();
        v.extend(speeds.iter().take(4));
        v.push(tau_m);
        let a = c.ask(&v);
        assert_eq!(a.len(), 10, "status, targets, rate and saturated");
        let mut targets = RotorVector::zeros();
        for i in 0..4 {
            targets[i] = a[1 + i];
        }
        Ok(RateAllocation {
            targets,
            rate: Wrench::new(a[5], a[6], a[7], a[8]),
            demanded: *rate,
            saturated: a[9] != 0.0,
        })
    }
}

/// Which parts of a run are the exported C.
#[derive(Clone, Copy, PartialEq)]
enum Flown {
    Rust,
    /// The law and the allocator (with feed-forward, whose desired rates come from the Rust position loop).
    LawAndAllocator,
    /// The whole exported stack: position loop, law and allocator.
    Stack,
}

/// One run's samples and its final distance to P5 (m).
fn fly(sc: &Scenario, speed: f64, seed: u64, exe: &Path, flown: Flown) -> (Vec<Sample>, f64) {
    let _cpu = OneCpu::pin();
    let b = sc.run_builder(speed).unwrap().seed(seed);
    let mut samples = Vec::new();
    let lag = (sc.attitude().law == LawKind::LagAware).then_some(sc.vehicle().tau_m);
    let law = || {
        let stateful = stateful(sc.attitude().law);
        let params = if stateful { Vec::new() } else { law_params(sc) };
        ExportedLaw { c: Harness::start(exe, "attitude", &params), lag, stateful }
    };
    let allocator = |rust| ExportedAllocator {
        rust,
        c: Harness::start(exe, "allocate", &[]),
        rate: lag.map(|_| Harness::start(exe, "allocate-rate", &[])),
        fallbacks: 0,
    };
    let end = match flown {
        Flown::Rust => {
            let mut sim = b.build().unwrap();
            sim.run(|s| samples.push(*s)).unwrap();
            sim.distance_to_end()
        }
        Flown::LawAndAllocator => {
            let mut sim = b.attitude(law()).build_with_allocator(allocator).unwrap();
            sim.run(|s| samples.push(*s)).unwrap();
            sim.distance_to_end()
        }
        Flown::Stack => {
            let position = ExportedPosition(Harness::start(exe, "position", &position_params(sc)));
            let mut sim = b.attitude(law()).position(position).build_with_allocator(allocator).unwrap();
            sim.run(|s| samples.push(*s)).unwrap();
            sim.distance_to_end()
        }
    };
    (samples, end)
}

fn peak_phi_deg(s: &[Sample]) -> f64 {
    s.iter().fold(0.0_f64, |m, x| m.max(x.phi)).to_degrees()
}

/// The largest difference of position (m), attitude and rate (rad/s) along two runs.
fn max_difference(a: &[Sample], b: &[Sample]) -> f64 {
    assert_eq!(a.len(), b.len(), "both runs last as long");
    a.iter().zip(b).map(|(x, y)| (x.r - y.r).amax().max((x.q - y.q).amax()).max((x.w - y.w).amax())).fold(0.0, f64::max)
}

/// The paper's scenario with the corrected law.
fn corrected() -> Scenario {
    Scenario::paper().with(&[Override::Law(LawKind::Corrected)]).unwrap()
}

/// The scenarios flown: the paper's mission at every speed, min-snap with
/// feed-forward at 2 m/s, and two points of specs/paper.toml's space.
fn cases() -> Vec<(String, Scenario, f64, u64)> {
    let paper = corrected();
    let mut out: Vec<(String, Scenario, f64, u64)> =
        paper.mission().speeds.iter().map(|&v| (format!("paper mission {v} m/s"), paper.clone(), v, 7)).collect();
    let ff = paper
        .with(&[Override::Reference(ReferenceKind::MinSnap), Override::FeedForward(true)])
        .expect("min-snap with feed-forward");
    out.push(("min-snap + ff 2 m/s".into(), ff, 2.0, 7));
    let specs = SpecSet::from_toml_str(PAPER_SPEC, "specs/paper.toml").unwrap();
    let problem = Problem::new(&paper, &specs, LawKind::Corrected);
    let n = specs.space.len();
    // Two points: each SIL flight is pipe-bound (three round trips a step), and CI's
    // time is kept under 30 minutes; the lag-aware and peer tests fly other points.
    for (k, u) in [0.2, 0.6].iter().enumerate() {
        // A diagonal of the unit cube, each coordinate shifted so the points differ per dimension.
        let coords: Vec<f64> = (0..n).map(|d| (u + 0.13 * d as f64) % 1.0).collect();
        let point = specs.space.point(&coords);
        let sc = problem.scenario_of(&point).unwrap();
        let speed = point.get(Dim::Speed).unwrap_or(1.0);
        let seed = point.get(Dim::Seed).unwrap_or(7.0) as u64;
        out.push((format!("space point {k}: {point}"), sc, speed, seed));
    }
    out
}

#[test]
fn the_exported_c_law_flies_as_the_rust_law() {
    let dir = tmp("sil");
    let paper = corrected();
    let double = harness(&paper, LawKind::Corrected, "double", &dir);
    let float = harness(&paper, LawKind::Corrected, "float", &dir);
    // The export carries the scenario's own gains, inertia and position loop, exactly.
    assert_eq!(Harness::start(&double, "attitude", &law_params(&paper)).init, law_params(&paper), "PARAMS_INIT");
    assert_eq!(
        Harness::start(&double, "position", &position_params(&paper)).init,
        position_params(&paper),
        "POSITION_PARAMS_INIT"
    );
    // Found by hostile testing: at a 180 deg error the sign of q_d decides the
    // torque, and the export chooses it as the simulator does (nalgebra sums
    // q_d . q_b as (0 + 2) + (1 + 3): -1e-18 here, where a sum in order gives +0).
    {
        let (q_b, q_d) = (Quat::new(0.6, 1e-9, 0.8, 0.0), Quat::new(0.8, -1e-9, -0.6, 0.0));
        let g = paper.attitude().gains();
        let mut law = quadstep::control::laws::CorrectedLaw::new(g.k5, g.k6, &paper.vehicle().inertia);
        let input = AttitudeInput {
            t: 0.0,
            q_b,
            w: Vector3::zeros(),
            q_d: quadstep::control::choose_sign(&q_d, &q_b),
            thrust: 0.0,
            rotor_speeds: RotorVector::zeros(),
            rates: None,
        };
        let rust = law.torque(&input);
        let flipped = law.torque(&AttitudeInput { q_d: -input.q_d, ..input });
        assert!((rust - flipped).norm() > 1.0, "the case turns on the sign: {rust} against {flipped}");
        let mut c = Harness::start(&double, "attitude", &law_params(&paper));
        let mut v = vec![0.0];
        v.extend(q_b.iter().chain(&[0.0; 3]).chain(q_d.iter()).chain(&[0.0; 6]));
        let a = c.ask(&v);
        assert_eq!(&a[1..4], rust.as_slice(), "the torque at a 180 deg error, q_d's sign chosen as the simulator does");
    }
    let radius = paper.mission().arrival_radius;
    for (what, sc, speed, seed) in cases() {
        let (rust, _) = fly(&sc, speed, seed, &double, Flown::Rust);
        let p_rust = peak_phi_deg(&rust);
        // The whole exported stack (position loop, law, allocator); with
        // feed-forward the desired rates come from the Rust position loop,
        // so there the law and the allocator fly.
        let parts: &[Flown] = if sc.attitude().feed_forward { &[Flown::LawAndAllocator] } else { &[Flown::Stack] };
        for &flown in parts {
            let part = if flown == Flown::Stack { "position loop + law + allocator" } else { "law + allocator" };
            let (c64, _) = fly(&sc, speed, seed, &double, flown);
            let d = max_difference(&rust, &c64);
            // Equal, not merely within the issue's 1e-9: the export claims bit for bit.
            assert_eq!(d, 0.0, "{what}, {part}: double export differs from the Rust code by {d:e}");
            let (c32, end) = fly(&sc, speed, seed, &float, flown);
            let d32 = max_difference(&rust, &c32);
            assert!(d32 > 0.0, "{what}, {part}: the float build rounds, so its run cannot equal the Rust code's");
            let p_c32 = peak_phi_deg(&c32);
            // The issue asks 0.1 deg; README states 2e-5 (measured 1.8e-5).
            assert!(
                (p_rust - p_c32).abs() <= 1e-4,
                "{what}, {part}: float peak Phi {p_c32:.6} deg against {p_rust:.6}"
            );
            if sc.flight().is_none() {
                assert!(end <= radius, "{what}, {part}: float export ends {end:.3} m from P5 (radius {radius} m)");
            }
            eprintln!(
                "{what}, {part}: double max difference {d:.1e}; float max difference {d32:.1e}, peak Phi {p_c32:.6} deg against {p_rust:.6}, ends {end:.4} m from P5"
            );
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_committed_example_is_a_fresh_export() {
    let dir = root().join("examples/export/corrected");
    for f in
        export(&Scenario::paper(), LawKind::Corrected, Language::C, "quadstep export --law corrected --lang c").unwrap()
    {
        let on_disk = std::fs::read(dir.join(&f.name)).unwrap_or_default();
        assert!(
            on_disk == f.bytes,
            "examples/export/corrected/{} differs from a fresh export: run `rm -r examples/export/corrected && quadstep export --law corrected --lang c --out examples/export/corrected`",
            f.name
        );
    }
}

#[test]
fn export_refuses_bad_input_before_writing() {
    let base = tmp("refusals");
    std::fs::create_dir_all(&base).unwrap();
    let run = |args: &[&str]| {
        let o = quadstep().arg("export").args(args).output().unwrap();
        (o.status.success(), String::from_utf8_lossy(&o.stderr).into_owned())
    };
    // It works, and writes the two files.
    let good = base.join("corrected");
    let (ok, err) = run(&["--law", "corrected", "--lang", "c", "--out", good.to_str().unwrap()]);
    assert!(ok, "{err}");
    assert!(good.join("quadstep_corrected.h").exists() && good.join("quadstep_corrected.c").exists());
    // An existing directory is refused, and left as it was.
    let before = std::fs::read(good.join("quadstep_corrected.h")).unwrap();
    let (ok, err) = run(&["--law", "paper", "--lang", "c", "--out", good.to_str().unwrap()]);
    assert!(!ok && err.contains("exists") && err.contains("never replaces"), "{err}");
    assert_eq!(std::fs::read(good.join("quadstep_corrected.h")).unwrap(), before);
    assert!(!good.join("quadstep_paper.h").exists());
    // Every built-in law exports, the peers too.
    for law in LawKind::PEERS {
        let d = base.join(law.name());
        let (ok, err) = run(&["--law", law.name(), "--lang", "c", "--out", d.to_str().unwrap()]);
        assert!(ok, "{law}: {err}");
        assert!(d.join(format!("quadstep_{}.c", law.name())).exists());
    }
    let out = base.join("none");
    // --lang rust writes every law too.
    for law in LawKind::ALL {
        let d = base.join(format!("rust-{}", law.name()));
        let (ok, err) = run(&["--law", law.name(), "--lang", "rust", "--out", d.to_str().unwrap()]);
        assert!(ok, "{law}: {err}");
        assert!(d.join("src/lib.rs").exists() && d.join("quadstep-alloc/src/rate.rs").exists(), "{law}");
    }
    assert!(!out.exists());
    // An unknown law or language: clap names the allowed values.
    let (ok, err) = run(&["--law", "pid", "--lang", "c", "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("possible values"), "{err}");
    let (ok, err) = run(&["--law", "corrected", "--lang", "fortran", "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("possible values"), "{err}");
    assert!(!out.exists());
    // A config that does not validate.
    let bad = base.join("bad.toml");
    let text = quadstep::params::PAPER_TOML.replacen("\nk5 = 12.0", "\nk5 = -1.0", 1);
    assert_ne!(text, quadstep::params::PAPER_TOML);
    std::fs::write(&bad, &text).unwrap();
    let (ok, err) =
        run(&["--config", bad.to_str().unwrap(), "--law", "corrected", "--lang", "c", "--out", out.to_str().unwrap()]);
    assert!(!ok && err.contains("k5"), "{err}");
    assert!(!out.exists());
    // A parent that is a file, and a destination that is the input.
    let file = base.join("plain");
    std::fs::write(&file, "x").unwrap();
    let (ok, err) = run(&["--lang", "c", "--out", file.join("x").to_str().unwrap()]);
    assert!(!ok && err.contains("not a directory"), "{err}");
    let (ok, err) = run(&["--config", bad.to_str().unwrap(), "--lang", "c", "--out", bad.to_str().unwrap()]);
    assert!(!ok, "{err}");
    assert_eq!(std::fs::read_to_string(&bad).unwrap(), text, "the input is untouched");
    // Nothing but what was asked for was left behind.
    let mut names: Vec<String> =
        std::fs::read_dir(&base).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert!(
        names.iter().all(|n| ["bad.toml", "corrected", "plain", "se3", "px4", "indi"].contains(&n.as_str())
            || n.starts_with("rust-")
            || (n.starts_with('.') && n.ends_with(".lock"))),
        "{names:?}"
    );
    std::fs::remove_dir_all(&base).ok();
}

/// README's "Deploying a law" snippet, compiled against the committed
/// example export and run: it prints the thrust and rotor speeds the Rust
/// position loop, law and allocator give at the same state.
#[test]
fn the_readme_snippet_compiles_and_runs() {
    let readme = std::fs::read_to_string(root().join("README.md")).unwrap();
    let section = readme.split("\n## Deploying a law\n").nth(1).expect("README has a Deploying a law section");
    let code = section.split("```c\n").nth(1).and_then(|c| c.split("\n```").next()).expect("a C snippet");
    let dir = tmp("readme");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("main.c"), code).unwrap();
    let example = root().join("examples/export/corrected");
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    // The same step in Rust: the position loop, the law, the allocator.
    let sc = corrected();
    let pc = sc.position_controller().evaluate(&Vector3::zeros(), &Vector3::zeros(), &Vector3::new(1.0, 0.0, 0.0));
    let input = AttitudeInput {
        t: 0.0,
        q_b: Quat::new(0.0, 0.0, 0.0, 1.0),
        w: Vector3::zeros(),
        q_d: quadstep::control::position::choose_sign(&pc.q_d, &Quat::new(0.0, 0.0, 0.0, 1.0)),
        thrust: pc.f,
        rotor_speeds: RotorVector::zeros(),
        rates: None,
    };
    let tau = sc.attitude_law().torque(&input);
    let (v, p) = (sc.vehicle(), sc.allocation());
    let a = Allocator::from_params(p, &v.geometry, v.speed_min, v.speed_max)
        .unwrap()
        .allocate(&Wrench::new(pc.f, tau.x, tau.y, tau.z))
        .unwrap();
    let want = format!(
        "thrust {:.3} N, rotor speeds {:.1} {:.1} {:.1} {:.1} rad/s, gave way {}",
        pc.f,
        a.speeds[0],
        a.speeds[1],
        a.speeds[2],
        a.speeds[3],
        a.gave_way().bits()
    );
    for real in ["double", "float"] {
        let exe = dir.join(format!("main-{real}"));
        let mut cmd = Command::new(&cc);
        cmd.args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]);
        if real == "float" {
            cmd.args(["-DQS_REAL=float", "-Wdouble-promotion"]);
        }
        let out = cmd
            .arg(dir.join("main.c"))
            .arg(example.join("quadstep_corrected.c"))
            .arg("-I")
            .arg(&example)
            .args(["-lm", "-o"])
            .arg(&exe)
            .output()
            .unwrap();
        assert!(out.status.success(), "README snippet ({real}): {}", String::from_utf8_lossy(&out.stderr));
        let run = Command::new(&exe).output().unwrap();
        let text = String::from_utf8_lossy(&run.stdout);
        assert!(run.status.success(), "README snippet ({real}) failed: {text}");
        assert_eq!(text.trim_end(), want, "{real}: the snippet against the Rust code");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Each refusal of the exported C returns its code and zeroes the output
/// (tests/c/export_errors.c, against fresh exports of every law linked into
/// one program, in float and double).
#[test]
fn the_exported_c_refuses_bad_input_with_its_code() {
    let dir = tmp("errors");
    std::fs::create_dir_all(&dir).unwrap();
    let sc = Scenario::paper();
    for law in LawKind::ALL {
        for f in export(&sc, law, Language::C, "test").unwrap() {
            std::fs::write(dir.join(&f.name), &f.bytes).unwrap();
        }
    }
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    for real in ["double", "float"] {
        let exe = dir.join(format!("errors-{real}"));
        let mut cmd = Command::new(&cc);
        cmd.args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-I"]).arg(&dir);
        if real == "float" {
            cmd.args(["-DQS_REAL=float", "-Wdouble-promotion"]);
        }
        let out = cmd
            .arg(root().join("tests/c/export_errors.c"))
            .arg(dir.join("quadstep_corrected.c"))
            .arg(dir.join("quadstep_paper.c"))
            .arg(dir.join("quadstep_lag_aware.c"))
            .arg(dir.join("quadstep_se3.c"))
            .arg(dir.join("quadstep_px4.c"))
            .arg(dir.join("quadstep_indi.c"))
            .args(["-lm", "-o"])
            .arg(&exe)
            .output()
            .unwrap();
        assert!(out.status.success(), "build ({real}): {}", String::from_utf8_lossy(&out.stderr));
        let run = Command::new(&exe).output().unwrap();
        let text = String::from_utf8_lossy(&run.stdout);
        assert!(run.status.success() && text.contains("all checks passed"), "{real}: {text}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// Found by hostile testing: the export deleted a user's `.<name>.staging`
/// directory (with the config it read), wrote a peer law's gains for the
/// corrected law when the config flew that peer, and pasted a path with
/// `*/` into C comments, ending them.
#[test]
fn export_touches_nothing_of_the_users_and_exports_the_laws_own_gains() {
    let base = tmp("hostile");
    std::fs::create_dir_all(&base).unwrap();
    // A user's directory named like a staging directory, holding the config.
    let theirs = base.join(".victim.staging");
    std::fs::create_dir_all(&theirs).unwrap();
    let se3 = quadstep::params::PAPER_TOML.replacen("\nlaw = \"paper\"", "\nlaw = \"se3\"", 1);
    assert_ne!(se3, quadstep::params::PAPER_TOML);
    // A path whose text would end a C comment and start code: x*/ int injected = 1; /*/c.toml
    let nested = theirs.join("x*/ int injected = 1; /*");
    std::fs::create_dir_all(&nested).unwrap();
    let config = nested.join("c.toml");
    std::fs::write(&config, &se3).unwrap();
    std::fs::write(theirs.join("notes.txt"), "precious").unwrap();
    let out = base.join("victim");
    let o = quadstep()
        .args(["export", "--law", "corrected", "--lang", "c", "--config"])
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(std::fs::read_to_string(theirs.join("notes.txt")).unwrap(), "precious", "the user's files are kept");
    assert_eq!(std::fs::read_to_string(&config).unwrap(), se3, "the input is kept");
    let h = std::fs::read_to_string(out.join("quadstep_corrected.h")).unwrap();
    // The corrected law's k5 and k6, not se3's.
    assert!(h.contains("#define QS_CORRECTED_PARAMS_INIT { QS_R(12.0), QS_R(4.0), {"), "{h}");
    assert!(
        h.contains("int injected") && !h.contains("*/ int injected"),
        "the path is recorded, and cannot end the comment"
    );
    // Both files still compile as they are (no text of the path became code).
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let built = Command::new(&cc)
        .args(["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c", "-o"])
        .arg(base.join("x.o"))
        .arg(out.join("quadstep_corrected.c"))
        .output()
        .unwrap();
    assert!(built.status.success(), "{}", String::from_utf8_lossy(&built.stderr));
    let mut names: Vec<String> =
        std::fs::read_dir(&base).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    names.sort();
    assert_eq!(names, [".victim.lock", ".victim.staging", "victim", "x.o"], "no staging of its own left behind");
    std::fs::remove_dir_all(&base).ok();
}

/// Demands of every kind from a fixed sequence: thrust 0-45 N, roll and
/// pitch within 4 N m, yaw within 10 N m (most saturate the paper's
/// rotors), every other one five times smaller (most of those are met).
fn demands(count: usize) -> Vec<Wrench> {
    let mut state: u64 = 12345;
    let mut next = move || {
        state = state.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..count)
        .map(|i| {
            let s = if i % 2 == 0 { 1.0 } else { 0.2 };
            Wrench::new(45.0 * next(), s * 8.0 * (next() - 0.5), s * 8.0 * (next() - 0.5), s * 20.0 * (next() - 0.5))
        })
        .collect()
}

/// The exported allocator solves the QP the Rust solver does: on 20,000
/// demands the same speeds and status to the bit, in double as the Rust f64
/// solver and in float as the Rust f32 one; and its fallback paths (the primal-dual and primal
/// active sets, and the enumeration of every active set, which the dual
/// method leaves to them too rarely to meet on any flight: never on these
/// demands) forced by their test hooks give the same optimum.
#[test]
fn the_exported_allocator_solves_as_the_rust_solver() {
    let dir = tmp("alloc");
    let sc = corrected();
    let (v, p) = (sc.vehicle(), sc.allocation());
    let mut rust = Allocator::from_params(p, &v.geometry, v.speed_min, v.speed_max).unwrap();
    let qp = QpData::new(&v.geometry, p.weights, p.regularization, v.speed_min, v.speed_max)
        .unwrap()
        .with_torque_bounds(TorqueBounds::ZeroToDemand);
    let mut rust32 =
        quadstep_alloc::ArraySolver::<f32, 16>::from_qp(qp.cast()).expect("the f32 solver of the paper's vehicle");
    let all = demands(20_000);
    fn status<T: quadstep_alloc::Real>(a: &quadstep_alloc::Allocation<T>) -> (u8, u8, u8) {
        (a.gave_way().bits(), a.rotors_at_min, a.rotors_at_max)
    }
    let mut saturated = 0;
    for (real, flags, count) in [
        ("double", &[][..], 20_000),
        ("double", &["-DQS_ALLOC_FORCE_FALLBACK"][..], 4_000),
        ("double", &["-DQS_ALLOC_FORCE_ENUMERATE"][..], 1_000),
        ("float", &[][..], 20_000),
    ] {
        let exe = harness_with(&sc, LawKind::Corrected, real, &dir, flags);
        let _cpu = OneCpu::pin();
        let mut c = Harness::start(&exe, "allocate", &[]);
        // Speeds, and the QP's variable x = (speed / speed_max)^2: near a
        // rotor at rest x = 1e-15 is 2e-5 rad/s, so the fallback paths,
        // which land there by other arithmetic, are compared in x.
        let (mut worst, mut worst_x, mut differ, mut fell_back) = (0.0_f64, 0.0_f64, 0, 0);
        let x = |s: &RotorVector| s.map(|w| (w / v.speed_max).powi(2));
        for d in &all[..count] {
            let (got, fb) = allocation_of(&c.ask(d.as_slice()), d);
            fell_back += usize::from(fb);
            let want = if real == "float" {
                let a = rust32.allocate(&d.map(|x| x as f32)).unwrap();
                (a.speeds.map(f64::from), status(&a))
            } else {
                let a = rust.allocate(d).unwrap();
                saturated += usize::from(flags.is_empty() && a.status != AllocStatus::Exact);
                (a.speeds, status(&a))
            };
            worst = worst.max((got.speeds - want.0).amax());
            worst_x = worst_x.max((x(&got.speeds) - x(&want.0)).amax());
            differ += usize::from(status(&got) != want.1);
        }
        let what = format!("{real} {}", flags.join(" "));
        eprintln!(
            "allocator ({what}): {count} demands, max speed difference {worst:.2e} rad/s (x: {worst_x:.1e}), {differ} statuses differ, {fell_back} fell back"
        );
        if real == "double" {
            if flags.is_empty() {
                assert!(worst <= 1e-9, "{what}: speeds differ from the Rust solver's by {worst:e} rad/s");
            }
            assert!(worst_x <= 1e-12, "{what}: x differs from the Rust solver's by {worst_x:e}");
            assert_eq!(differ, 0, "{what}: statuses differ from the Rust solver's");
            if flags.is_empty() {
                assert_eq!(fell_back, 0, "{what}: the dual method settles every demand, as the Rust solver's does");
            } else {
                assert!(fell_back > 0, "{what}: the hook leaves the dual method");
            }
        } else {
            // The float tables are the Rust f32 solver's own numbers, so the
            // float build is that solver, to the bit.
            assert!(worst == 0.0, "float: speeds differ from the Rust f32 solver's by {worst:e} rad/s");
            assert_eq!(differ, 0, "float: statuses differ from the Rust f32 solver's");
        }
    }
    assert!(saturated > 10_000, "most demands saturate ({saturated})");
    std::fs::remove_dir_all(&dir).ok();
}

/// Item 5: the Crazyflie adapter (examples/crazyflie), compiled with an
/// export of examples/crazyflie/crazyflie.toml against minimal declarations
/// of the firmware's types (tests/c/crazyflie, written from its public
/// headers) and run through the hooks as the stabilizer calls them
/// (tests/c/crazyflie/driver.c: the frames and units checked by which motors
/// answer each attitude error, rate and setpoint, and against the export's
/// own answer for the units). And the config flies the paper's mission in
/// quadstep's simulation as its comment says.
#[test]
fn the_crazyflie_adapter_maps_the_firmwares_frames() {
    let config = root().join("examples/crazyflie/crazyflie.toml");
    let sc = Scenario::from_file(&config).expect("the Crazyflie config validates");
    let dir = tmp("crazyflie");
    std::fs::create_dir_all(&dir).unwrap();
    for f in export(&sc, LawKind::Corrected, Language::C, "test").unwrap() {
        std::fs::write(dir.join(&f.name), &f.bytes).unwrap();
    }
    let cc = std::env::var("CC").unwrap_or_else(|_| "cc".into());
    let exe = dir.join("driver");
    // The firmware builds as gnu11 (its types use anonymous unions); float, as its FPU.
    let out = Command::new(&cc)
        .args(["-std=gnu11", "-O2", "-ffp-contract=off", "-DQS_REAL=float", "-Wall", "-Wextra", "-Werror"])
        .arg("-Wdouble-promotion")
        .arg("-I")
        .arg(root().join("tests/c/crazyflie"))
        .arg("-I")
        .arg(&dir)
        .arg(root().join("tests/c/crazyflie/driver.c"))
        .arg(root().join("examples/crazyflie/quadstep_oot_controller.c"))
        .arg(dir.join("quadstep_corrected.c"))
        .args(["-lm", "-o"])
        .arg(&exe)
        .output()
        .unwrap();
    assert!(out.status.success(), "adapter build: {}", String::from_utf8_lossy(&out.stderr));
    let run = Command::new(&exe).output().unwrap();
    let text = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success() && text.contains("all checks passed"), "{text}");
    // The config's claim: the paper's mission at 1 m/s, peak Phi 3.7 deg, 9 mm from P5, 41 % of the steps saturated.
    let mut sim = sc.run_builder(1.0).unwrap().seed(7).build().unwrap();
    let (mut peak, mut saturated, mut steps) = (0.0_f64, 0, 0);
    sim.run(|s| {
        peak = peak.max(s.phi);
        saturated += usize::from(s.saturated);
        steps += 1;
    })
    .unwrap();
    let (peak, share, end) = (peak.to_degrees(), saturated as f64 / steps as f64, sim.distance_to_end());
    eprintln!("crazyflie.toml: peak Phi {peak:.2} deg, {:.1} % saturated, ends {end:.4} m from P5", 100.0 * share);
    assert!(peak < 4.0 && share < 0.45 && end < 0.01, "peak {peak} deg, saturated {share}, end {end} m");
    // The cause of the saturation the config names: the gyro noise (without it, 0.2 %).
    let text = std::fs::read_to_string(&config).unwrap();
    let quiet = text.replacen("\ngyro_noise_variance = 0.005 ", "\ngyro_noise_variance = 0.0 ", 1);
    assert_ne!(quiet, text);
    let sc = Scenario::from_toml_str(&quiet, "crazyflie.toml without gyro noise").unwrap();
    let mut sim = sc.run_builder(1.0).unwrap().seed(7).build().unwrap();
    let (mut saturated, mut steps) = (0, 0);
    sim.run(|s| {
        saturated += usize::from(s.saturated);
        steps += 1;
    })
    .unwrap();
    let quiet_share = saturated as f64 / steps as f64;
    eprintln!("crazyflie.toml without gyro noise: {:.1} % saturated", 100.0 * quiet_share);
    assert!(quiet_share < 0.01, "without gyro noise {quiet_share} of the steps saturate");
    std::fs::remove_dir_all(&dir).ok();
}

/// The lag-aware law's export (its torque rate through the rotors' lag, the
/// rate allocator, the position loop) flown as its whole stack on the
/// paper's mission at every speed and on a point of specs/paper.toml's
/// space: in double equal to the Rust code to the bit, in float within 1e-4
/// deg of peak Phi and reaching P5.
#[test]
fn the_exported_lag_aware_law_flies_as_the_rust_law() {
    let dir = tmp("sil-lag");
    let lag = Scenario::paper().with(&[Override::Law(LawKind::LagAware)]).unwrap();
    let double = harness(&lag, LawKind::LagAware, "double", &dir);
    let float = harness(&lag, LawKind::LagAware, "float", &dir);
    assert_eq!(Harness::start(&double, "attitude", &law_params(&lag)).init, law_params(&lag), "PARAMS_INIT");
    let radius = lag.mission().arrival_radius;
    let specs = SpecSet::from_toml_str(PAPER_SPEC, "specs/paper.toml").unwrap();
    let problem = Problem::new(&lag, &specs, LawKind::LagAware);
    let mut cases: Vec<(String, Scenario, f64, u64)> =
        lag.mission().speeds.iter().map(|&v| (format!("paper mission {v} m/s"), lag.clone(), v, 7)).collect();
    for (k, u) in [0.3].iter().enumerate() {
        let coords: Vec<f64> = (0..specs.space.len()).map(|d| (u + 0.13 * d as f64) % 1.0).collect();
        let point = specs.space.point(&coords);
        let sc = problem.scenario_of(&point).unwrap();
        let speed = point.get(Dim::Speed).unwrap_or(1.0);
        let seed = point.get(Dim::Seed).unwrap_or(7.0) as u64;
        cases.push((format!("space point {k}: {point}"), sc, speed, seed));
    }
    for (what, sc, speed, seed) in cases {
        let (rust, _) = fly(&sc, speed, seed, &double, Flown::Rust);
        let p_rust = peak_phi_deg(&rust);
        let (c64, _) = fly(&sc, speed, seed, &double, Flown::Stack);
        let d = max_difference(&rust, &c64);
        assert_eq!(d, 0.0, "{what}: double export differs from the Rust code by {d:e}");
        let (c32, end) = fly(&sc, speed, seed, &float, Flown::Stack);
        let p_c32 = peak_phi_deg(&c32);
        assert!((p_rust - p_c32).abs() <= 1e-4, "{what}: float peak Phi {p_c32:.6} deg against {p_rust:.6}");
        if sc.flight().is_none() {
            assert!(end <= radius, "{what}: float export ends {end:.3} m from P5 (radius {radius} m)");
        }
        eprintln!(
            "lag-aware, {what}: double max difference {d:.1e}; float max difference {:.1e}, peak Phi {p_c32:.6} deg against {p_rust:.6}, ends {end:.4} m from P5",
            max_difference(&rust, &c32)
        );
    }
    // The no_std Rust export of the same law: it builds for thumbv7em, its control step is
    // its stages, and its whole stack flies the paper's mission at 1 m/s as the workbench.
    let (sil64, sil32) = rust_harness(&lag, LawKind::LagAware, &dir.join("rust"), false);
    assert_eq!(Harness::start(&sil64, "attitude", &law_params(&lag)).init, law_params(&lag), "LawParams");
    // The flights below give the rate allocator the simulator's tau_eff; Controller::step forms
    // its own, which must be the simulator's (its other stages are flown).
    let (h, tau_m) = (lag.sim().control_dt(), lag.vehicle().tau_m);
    let tau_eff = h / -(-h / tau_m).exp_m1();
    for exe in [&sil64, &sil32] {
        let run = Command::new(exe).arg("step-check").output().unwrap();
        let text = String::from_utf8_lossy(&run.stdout);
        assert!(run.status.success() && text.starts_with("ok"), "{}: {text}", exe.display());
        if exe == &sil64 {
            let got: f64 = text.trim().rsplit(' ').next().and_then(|x| x.parse().ok()).expect("tau_eff printed");
            assert_eq!(got, tau_eff, "the crate's tau_eff against the simulator's");
        }
        eprintln!("rust export, lag-aware, {}: {}", exe.display(), text.trim());
    }
    let (rust, _) = fly(&lag, 1.0, 7, &sil64, Flown::Rust);
    let (r64, _) = fly(&lag, 1.0, 7, &sil64, Flown::Stack);
    let d = max_difference(&rust, &r64);
    assert_eq!(d, 0.0, "lag-aware, paper mission 1 m/s: the f64 Rust export differs from the workbench by {d:e}");
    let (r32, end) = fly(&lag, 1.0, 7, &sil32, Flown::Stack);
    let (p, p32) = (peak_phi_deg(&rust), peak_phi_deg(&r32));
    assert!((p - p32).abs() <= 1e-4, "lag-aware: the f32 Rust export's peak Phi {p32:.6} deg against {p:.6}");
    assert!(end <= radius, "lag-aware: the f32 Rust export ends {end:.3} m from P5 (radius {radius} m)");
    eprintln!(
        "rust export, lag-aware, paper mission 1 m/s: f64 max difference {d:.1e}; f32 max difference {:.1e}, peak Phi {p32:.6} deg against {p:.6}, ends {end:.4} m from P5",
        max_difference(&rust, &r32)
    );
    std::fs::remove_dir_all(&dir).ok();
}

/// The peer laws (SE(3), PX4, INDI: hand-written Rust, their C a port of it)
/// fly as the Rust laws: the exported law and allocator on the paper's mission at
/// every speed and on a point of specs/paper.toml's space (SE(3) also with
/// feed-forward on the min-snap mission). PX4 and INDI keep memory between
/// steps and fly their export's own parameters, so each scenario has its own
/// export.
#[test]
fn the_exported_peer_laws_fly_as_the_rust_laws() {
    let dir = tmp("sil-peers");
    let specs = SpecSet::from_toml_str(PAPER_SPEC, "specs/paper.toml").unwrap();
    // One thread per law: a flight waits on its pipes, so three keep two cores busy.
    let fly_law = |law: LawKind| {
        let base = Scenario::paper().with(&[Override::Law(law)]).unwrap();
        let radius = base.mission().arrival_radius;
        let problem = Problem::new(&base, &specs, law);
        let mut cases: Vec<(String, Scenario, f64, u64)> =
            base.mission().speeds.iter().map(|&v| (format!("paper mission {v} m/s"), base.clone(), v, 7)).collect();
        if law == LawKind::Se3 {
            let ff = base
                .with(&[Override::Reference(ReferenceKind::MinSnap), Override::FeedForward(true)])
                .expect("min-snap with feed-forward");
            cases.push(("min-snap + ff 2 m/s".into(), ff, 2.0, 7));
        }
        let coords: Vec<f64> = (0..specs.space.len()).map(|d| (0.45 + 0.13 * d as f64) % 1.0).collect();
        let point = specs.space.point(&coords);
        cases.push((
            format!("space point: {point}"),
            problem.scenario_of(&point).unwrap(),
            point.get(Dim::Speed).unwrap_or(1.0),
            point.get(Dim::Seed).unwrap_or(7.0) as u64,
        ));
        let mut built: Option<(Scenario, PathBuf, PathBuf)> = None;
        for (k, (what, sc, speed, seed)) in cases.into_iter().enumerate() {
            if built.as_ref().is_none_or(|(b, _, _)| b != &sc) {
                let d = dir.join(format!("{}-{k}", law.name()));
                built = Some((sc.clone(), harness(&sc, law, "double", &d), harness(&sc, law, "float", &d)));
            }
            let (_, double, float) = built.as_ref().unwrap();
            // The law and the allocator: the position loop's export is the same code for every
            // law, flown as a whole stack by the tests above (and its control step by export_errors.c).
            let flown = Flown::LawAndAllocator;
            let (rust, rust_end) = fly(&sc, speed, seed, double, Flown::Rust);
            let p_rust = peak_phi_deg(&rust);
            let (c64, _) = fly(&sc, speed, seed, double, flown);
            let d = max_difference(&rust, &c64);
            assert_eq!(d, 0.0, "{law}, {what}: double export differs from the Rust law by {d:e}");
            let (c32, end) = fly(&sc, speed, seed, float, flown);
            let d32 = max_difference(&rust, &c32);
            let p_c32 = peak_phi_deg(&c32);
            assert!((p_rust - p_c32).abs() <= 0.01, "{law}, {what}: float peak Phi {p_c32:.6} deg against {p_rust:.6}");
            if sc.flight().is_none() {
                // Where the Rust law reaches P5 the float export does; where it does not
                // (PX4 at the paper's scenario ends a few cm out), the export ends where it does.
                if rust_end <= radius {
                    assert!(end <= radius, "{law}, {what}: float export ends {end:.3} m from P5 (radius {radius} m)");
                }
                assert!(
                    (end - rust_end).abs() <= 1e-3,
                    "{law}, {what}: float export ends {end:.4} m from P5, the Rust law {rust_end:.4} m"
                );
            }
            eprintln!(
                "{law}, {what}: double max difference {d:.1e}; float max difference {d32:.1e}, peak Phi {p_c32:.6} deg against {p_rust:.6}, ends {end:.4} m from P5 (Rust {rust_end:.4} m)"
            );
        }
    };
    std::thread::scope(|s| {
        for law in LawKind::PEERS {
            s.spawn(move || fly_law(law));
        }
    });
    std::fs::remove_dir_all(&dir).ok();
}

/// Export `law` of `sc` as a no_std Rust crate into `dir/crate` and build it
/// for the bare-metal Cortex-M4F target (no std, no heap), without warnings:
/// `(the crate's directory, the target directory)`.
fn rust_thumb(sc: &Scenario, law: LawKind, dir: &Path) -> (PathBuf, PathBuf) {
    const TARGET: &str = "thumbv7em-none-eabihf";
    let krate = dir.join("crate");
    for f in export(sc, law, Language::Rust, "test").unwrap() {
        let p = krate.join(&f.name);
        std::fs::create_dir_all(p.parent().unwrap()).unwrap();
        std::fs::write(p, &f.bytes).unwrap();
    }
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    // The bare-metal build shares the no_std test's target directory (its nalgebra is the same).
    let installed = Command::new("rustup").args(["target", "list", "--installed"]).output();
    if !installed.is_ok_and(|o| String::from_utf8_lossy(&o.stdout).lines().any(|l| l == TARGET)) {
        let add = Command::new("rustup").args(["target", "add", TARGET]).output().expect("rustup runs");
        assert!(add.status.success(), "rustup target add {TARGET}: {}", String::from_utf8_lossy(&add.stderr));
    }
    let target_dir = root().join("target/no-std");
    let thumb = Command::new(&cargo)
        .args(["build", "--release", "--lib", "--target", TARGET, "--manifest-path"])
        .arg(krate.join("Cargo.toml"))
        .arg("--target-dir")
        .arg(&target_dir)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&thumb.stderr);
    assert!(thumb.status.success(), "the Rust export of {law} for {TARGET}:\n{stderr}");
    assert!(!stderr.contains("warning"), "the Rust export of {law} builds with warnings:\n{stderr}");
    (krate, target_dir)
}

/// [`rust_thumb`], then its SIL harness (tests/rust_export/sil.rs) for the
/// host: `(sil64, sil32)`, copied into `dir`. The crate takes `sin`, `tan` and
/// the like from the libm crate (no_std); with `system_libm` the harness turns
/// on nalgebra's `std`, so that they are the system's, as the workbench's are.
fn rust_harness(sc: &Scenario, law: LawKind, dir: &Path, system_libm: bool) -> (PathBuf, PathBuf) {
    let (_, target_dir) = rust_thumb(sc, law, dir);
    let sil = dir.join("sil");
    std::fs::create_dir_all(sil.join("src")).unwrap();
    std::fs::write(
        sil.join("Cargo.toml"),
        format!(
            "[package]\nname = \"quadstep-export-sil-{id}\"\nversion = \"0.1.0\"\nedition = \"2024\"\npublish = false\n\n[features]\ndefault = [{features}]\nse3 = []\nstateful = []\nindi = []\nlag = []\n\n[dependencies]\ncontroller = {{ package = \"quadstep-{}\", path = \"../crate\" }}\n{std}\n[[bin]]\nname = \"sil64-{id}\"\npath = \"src/sil64.rs\"\n\n[[bin]]\nname = \"sil32-{id}\"\npath = \"src/sil32.rs\"\n\n[workspace]\n",
            law.name(),
            id = law.name(),
            std = if system_libm { "nalgebra = { version = \"0.35\", features = [\"std\"] }\n" } else { "" },
            features = match law {
                LawKind::Se3 => "\"se3\"",
                LawKind::Px4 => "\"stateful\"",
                LawKind::Indi => "\"stateful\", \"indi\"",
                LawKind::LagAware => "\"lag\"",
                _ => "",
            }
        ),
    )
    .unwrap();
    std::fs::copy(root().join("tests/rust_export/sil.rs"), sil.join("src/sil.rs")).unwrap();
    for (bin, t) in [("sil64", "f64"), ("sil32", "f32")] {
        std::fs::write(
            sil.join(format!("src/{bin}.rs")),
            format!("mod sil;\n\nfn main() -> std::process::ExitCode {{\n    sil::run::<{t}>()\n}}\n"),
        )
        .unwrap();
    }
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let host = Command::new(&cargo)
        .args(["build", "--release", "--manifest-path"])
        .arg(sil.join("Cargo.toml"))
        .arg("--target-dir")
        .arg(&target_dir)
        .output()
        .unwrap();
    assert!(host.status.success(), "the Rust export's SIL harness:\n{}", String::from_utf8_lossy(&host.stderr));
    // Each law's harness has its own binaries (tests build them into one target directory at
    // once), copied out before another build of the same law's harness replaces them.
    let (sil64, sil32) = (dir.join("sil64"), dir.join("sil32"));
    std::fs::copy(target_dir.join(format!("release/sil64-{}", law.name())), &sil64).unwrap();
    std::fs::copy(target_dir.join(format!("release/sil32-{}", law.name())), &sil32).unwrap();
    (sil64, sil32)
}

/// The no_std Rust export (`--lang rust`) builds for thumbv7em-none-eabihf
/// and, built for the host, flies as the Rust law: the whole exported stack
/// (position loop, law and quadstep-alloc's solver) equal to the workbench's
/// in f64, and within 0.1 deg of peak Phi in f32, reaching P5, on the
/// paper's mission at every speed (min-snap with feed-forward: law and
/// allocator).
#[test]
fn the_exported_rust_crate_flies_as_the_rust_law() {
    let dir = tmp("rust-export");
    let paper = corrected();
    let (sil64, sil32) = rust_harness(&paper, LawKind::Corrected, &dir, false);
    assert_eq!(Harness::start(&sil64, "attitude", &law_params(&paper)).init, law_params(&paper), "LawParams");
    assert_eq!(
        Harness::start(&sil64, "position", &position_params(&paper)).init,
        position_params(&paper),
        "PositionParams"
    );
    // Controller::step is its three stages, in both precisions.
    for exe in [&sil64, &sil32] {
        let run = Command::new(exe).arg("step-check").output().unwrap();
        let text = String::from_utf8_lossy(&run.stdout);
        assert!(run.status.success() && text.starts_with("ok"), "{}: {text}", exe.display());
        eprintln!("rust export, {}: {}", exe.display(), text.trim());
    }
    // The paper law's crate builds for the bare-metal target too.
    rust_thumb(&paper, LawKind::Paper, &dir.join("paper"));
    let radius = paper.mission().arrival_radius;
    let cases: Vec<_> = cases().into_iter().take(4).collect();
    std::thread::scope(|s| {
        for (what, sc, speed, seed) in &cases {
            let (sil64, sil32) = (&sil64, &sil32);
            s.spawn(move || {
                let flown = if sc.attitude().feed_forward { Flown::LawAndAllocator } else { Flown::Stack };
                let (rust, _) = fly(sc, *speed, *seed, sil64, Flown::Rust);
                let (r64, _) = fly(sc, *speed, *seed, sil64, flown);
                let d = max_difference(&rust, &r64);
                assert_eq!(d, 0.0, "{what}: the f64 Rust export differs from the workbench by {d:e}");
                let (r32, end) = fly(sc, *speed, *seed, sil32, flown);
                let (p, p32) = (peak_phi_deg(&rust), peak_phi_deg(&r32));
                assert!((p - p32).abs() <= 1e-4, "{what}: f32 peak Phi {p32:.6} deg against {p:.6}");
                assert!(end <= radius, "{what}: the f32 export ends {end:.3} m from P5 (radius {radius} m)");
                eprintln!(
                    "rust export, {what}: f64 max difference {d:.1e}; f32 max difference {:.1e}, peak Phi {p32:.6} deg against {p:.6}, ends {end:.4} m from P5",
                    max_difference(&rust, &r32)
                );
            });
        }
    });
    std::fs::remove_dir_all(&dir).ok();
}

/// The peer laws' no_std Rust export (`--lang rust --law se3|px4|indi`): each
/// crate builds for thumbv7em-none-eabihf without warnings; built for the
/// host, its `Controller::step` equals its stages (a law with memory: the
/// memory too, and a step refused before or after the law ran leaves it as it
/// was) in f32 and f64; its f64 law equals the workbench's step by step on
/// the 3,000 random steps of the C test below (PX4: built with the system's
/// libm); and law + allocator fly the paper's mission at 1 m/s (SE(3):
/// min-snap with feed-forward at 2 m/s) equal to the workbench in f64 (PX4,
/// with the libm crate's sin and cos: within 1e-9), within 0.01 deg of peak
/// Phi in f32 and ending where it ends.
#[test]
fn the_exported_rust_peer_crates_fly_as_the_rust_laws() {
    let dir = tmp("rust-peers");
    // One thread per law: the builds wait on cargo's lock, the flights on their pipes.
    std::thread::scope(|s| {
        for law in LawKind::PEERS {
            let dir = &dir;
            s.spawn(move || {
                let base = Scenario::paper().with(&[Override::Law(law)]).unwrap();
                let (sil64, sil32) = rust_harness(&base, law, &dir.join(law.name()), false);
                for exe in [&sil64, &sil32] {
                    let run = Command::new(exe).arg("step-check").output().unwrap();
                    let text = String::from_utf8_lossy(&run.stdout);
                    assert!(run.status.success() && text.starts_with("ok"), "{}: {text}", exe.display());
                    eprintln!("rust export, {law}, {}: {}", exe.display(), text.trim());
                }
                // PX4 calls asin, acos, sin and cos, which the no_std crate takes from the libm
                // crate and the workbench from the system's libm. They differ in the last bit now
                // and then, and at an error of exactly 180 deg that decides PX4's branch (the sign
                // of a quaternion with a zero scalar part: its law is discontinuous there), so its
                // steps are compared with the system's functions, as the workbench has them.
                let steps = if law == LawKind::Px4 {
                    rust_harness(&base, law, &dir.join(format!("{}-system-libm", law.name())), true).0
                } else {
                    sil64.clone()
                };
                let corners = peer_steps_equal(law, &base, &steps);
                eprintln!("rust export, {law}: 3,000 random steps ({corners} at 180 deg) equal to the workbench's");
                let (sc, speed, what) = if law == LawKind::Se3 {
                    let ff = base
                        .with(&[Override::Reference(ReferenceKind::MinSnap), Override::FeedForward(true)])
                        .expect("min-snap with feed-forward");
                    (ff, 2.0, "min-snap + ff 2 m/s")
                } else {
                    (base, 1.0, "paper mission 1 m/s")
                };
                let (rust, rust_end) = fly(&sc, speed, 7, &sil64, Flown::Rust);
                let (r64, _) = fly(&sc, speed, 7, &sil64, Flown::LawAndAllocator);
                let d = max_difference(&rust, &r64);
                // The issue's 1e-9 where libm enters (PX4), to the bit elsewhere.
                let bound = if law == LawKind::Px4 { 1e-9 } else { 0.0 };
                assert!(d <= bound, "{law}, {what}: the f64 Rust export differs from the workbench by {d:e}");
                let (r32, end) = fly(&sc, speed, 7, &sil32, Flown::LawAndAllocator);
                let (p, p32) = (peak_phi_deg(&rust), peak_phi_deg(&r32));
                assert!((p - p32).abs() <= 0.01, "{law}, {what}: f32 peak Phi {p32:.6} deg against {p:.6}");
                assert!(
                    (end - rust_end).abs() <= 1e-3,
                    "{law}, {what}: the f32 export ends {end:.4} m from P5, the workbench {rust_end:.4} m"
                );
                eprintln!(
                    "rust export, {law}, {what}: f64 max difference {d:.1e}; f32 max difference {:.1e}, peak Phi {p32:.6} deg against {p:.6}, ends {end:.4} m from P5 (workbench {rust_end:.4} m)",
                    max_difference(&rust, &r32)
                );
            });
        }
    });
    std::fs::remove_dir_all(&dir).ok();
}

/// The peer laws' C equals the Rust law step by step off the mission too,
/// where the branches a port would most likely get wrong are: 3,000 random
/// steps per law with attitudes anywhere, a quarter of them 180 deg from the
/// setpoint (about the body x, y or z axis, or any axis; PX4's opposite-thrust
/// corner and shortest-arc branch) with either sign of q_d, rates up to 40
/// rad/s (past PX4's rate limits and its integrator's 400 deg/s cut), rotor
/// speeds anywhere within the limits, the period changing now and then (the
/// filters made again), and SE(3) with and without feed-forward. Torques
/// compared to the bit.
#[test]
fn the_exported_peer_laws_equal_the_rust_laws_step_by_step() {
    let dir = tmp("peer-steps");
    for law in LawKind::PEERS {
        let sc = Scenario::paper().with(&[Override::Law(law)]).unwrap();
        let exe = harness(&sc, law, "double", &dir.join(law.name()));
        let corners = peer_steps_equal(law, &sc, &exe);
        eprintln!("{law}: 3,000 random steps ({corners} of them 180 deg from the setpoint) equal to the bit");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// 3,000 random steps of `law` (see the test above) asked of the exported
/// harness `exe` and of the Rust law, torques compared to the bit: the
/// number of steps 180 deg from the setpoint.
fn peer_steps_equal(law: LawKind, sc: &Scenario, exe: &Path) -> usize {
    use quadstep::control::{AttitudeDesign, DesiredRates, choose_sign};
    use quadstep::quat;
    let mut seed = 0x9e37_79b9_7f4a_7c15u64;
    let mut u = move || {
        seed = seed.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
        (seed >> 11) as f64 / 9_007_199_254_740_992.0
    };
    let _cpu = OneCpu::pin();
    let mut c = Harness::start(exe, "attitude", &if stateful(law) { Vec::new() } else { law_params(sc) });
    if law == LawKind::Se3 {
        assert_eq!(c.init, law_params(sc), "the SE(3) export's parameters are the scenario's k_R, k_w and J");
    }
    let mut rust = law.controller(&sc.attitude().gains(), sc.vehicle());
    let v = sc.vehicle();
    let (mut t, mut corners) = (0.0, 0);
    for k in 0..3000 {
        t += [1e-3, 1e-3, 1e-3, 2e-3, 5e-4][(u() * 5.0) as usize % 5];
        let q_b = quat::normalize(&Quat::new(u() - 0.5, u() - 0.5, u() - 0.5, u() - 0.5));
        let q_d = if k % 4 == 0 {
            // 180 deg from q_b about a body axis, or about any axis.
            corners += 1;
            let a = match k % 16 {
                0 => Vector3::x(),
                4 => Vector3::y(),
                8 => Vector3::z(),
                _ => Vector3::new(u() - 0.5, u() - 0.5, u() - 0.5).normalize(),
            };
            quat::product(&q_b, &Quat::new(a.x, a.y, a.z, 0.0))
        } else {
            quat::normalize(&Quat::new(u() - 0.5, u() - 0.5, u() - 0.5, u() - 0.5))
        };
        let q_d = if u() < 0.5 { -q_d } else { q_d };
        let scale = 10f64.powf(-2.0 + 3.6 * u());
        let w = Vector3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 2.0 * scale;
        let mut rotor_speeds = RotorVector::zeros();
        for i in 0..4 {
            rotor_speeds[i] = v.speed_min + (v.speed_max - v.speed_min) * u();
        }
        let rates = (law == LawKind::Se3 && k % 2 == 1).then(|| DesiredRates {
            w_d: Vector3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 4.0,
            w_d_dot: Vector3::new(u() - 0.5, u() - 0.5, u() - 0.5) * 40.0,
            w_d_ddot: Vector3::zeros(),
        });
        let input = AttitudeInput { t, q_b, w, q_d: choose_sign(&q_d, &q_b), thrust: 0.0, rotor_speeds, rates };
        let want = rust.torque(&input);
        let (has, w_d, w_d_dot) = rates.map_or((0.0, Vector3::zeros(), Vector3::zeros()), |r| (1.0, r.w_d, r.w_d_dot));
        let mut ask = if stateful(law) { vec![t] } else { Vec::new() };
        ask.push(has);
        // The C gets q_d with the sign it was drawn with: it chooses the sign itself.
        ask.extend(q_b.iter().chain(w.iter()).chain(q_d.iter()).chain(w_d.iter()).chain(w_d_dot.iter()));
        if stateful(law) {
            ask.extend(rotor_speeds.iter().take(4));
        }
        let got = c.ask(&ask);
        assert_eq!(&got[1..4], want.as_slice(), "{law}, step {k}: q_b {q_b:?}, q_d {q_d:?}, w {w:?}");
    }
    corners
}

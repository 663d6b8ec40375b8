//! The stages of one closed-loop control step, each timed alone on the state
//! the full loop reaches 3 s into the paper's mission at 1 m/s (the state
//! `control_step` runs from): where the step's time goes (issue 16, item 1).
//! The stages are the ones `Simulator::step` calls, in its order; their sum
//! is close to, not equal to, `control_step` (no shared caches, no pipelining
//! between stages).

use criterion::{Criterion, criterion_group, criterion_main};
use quadstep::allocation::{Allocator, Wrench};
use quadstep::control::{AttitudeController, AttitudeInput, PositionControl, PositionInput, choose_sign};
use quadstep::params::Scenario;
use quadstep::plant::disturbance::GaussMarkov;
use quadstep::plant::sensors::Sensors;
use quadstep::plant::{Plant, PlantState};
use quadstep::quat;
use quadstep::sim::Reference as _;
use rand::{RngExt, SeedableRng};
use rand_distr::StandardNormal;
use rand_xoshiro::Xoshiro256PlusPlus;
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let sc = Scenario::paper();
    let mut sim = sc.run_builder(1.0).unwrap().seed(7).steps(u64::MAX).build().unwrap();
    for _ in 0..3000 {
        sim.step().unwrap();
    }
    let s: PlantState = *sim.state();
    let t = 3.0;
    let v = sc.vehicle();
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(1);
    let sensors = Sensors::new(sc.sensors(), &mut rng);
    let mut position = sc.position_controller();
    let mut attitude = sc.attitude_law();
    let mut alloc = Allocator::from_params(sc.allocation(), &v.geometry, v.speed_min, v.speed_max).unwrap();
    let plant = Plant::nominal(v).unwrap();
    let h = sim.dt() / sc.sim().plant_substeps as f64;
    let decay = (plant.rotors.decay(0.5 * h), plant.rotors.decay(h));
    let d = sc.disturbance();
    let (mut force, mut torque) =
        (GaussMarkov::new(d.beta_f, d.alpha_f, h), GaussMarkov::new(d.beta_tau, d.alpha_tau, h));
    force.start(&mut rng);
    torque.start(&mut rng);

    // The values each stage hands the next, computed once.
    let r_d = sim.reference().position(t);
    let m = sensors.measure(&s.r, &s.v, &s.q, &s.w, &mut rng);
    let pc = position.command(&PositionInput::at_rest(t, m.r, m.v, r_d));
    let q_d = choose_sign(&pc.q_d, &m.q);
    let input = AttitudeInput { t, q_b: m.q, w: m.w, q_d, thrust: pc.f, rotor_speeds: s.rotor, rates: None };
    let tau = attitude.torque(&input);
    let demand = Wrench::new(pc.f, tau.x, tau.y, tau.z);
    let speeds = alloc.allocate(&demand).unwrap().speeds;
    let target = plant.rotors.target(&(speeds / plant.rotors.k_m));

    let mut g = c.benchmark_group("stage");
    g.bench_function("1_reference", |b| b.iter(|| black_box(sim.reference().position(black_box(t)))));
    g.bench_function("2_sensors_with_noise", |b| {
        b.iter(|| black_box(sensors.measure(black_box(&s.r), &s.v, &s.q, &s.w, &mut rng)))
    });
    g.bench_function("3_position_control", |b| {
        b.iter(|| black_box(position.command(black_box(&PositionInput::at_rest(t, m.r, m.v, r_d)))))
    });
    g.bench_function("4_attitude_law", |b| {
        b.iter(|| {
            let q_d = choose_sign(black_box(&pc.q_d), &m.q);
            black_box(attitude.torque(black_box(&AttitudeInput {
                t,
                q_b: m.q,
                w: m.w,
                q_d,
                thrust: pc.f,
                rotor_speeds: s.rotor,
                rates: None,
            })))
        })
    });
    g.bench_function("5_allocation", |b| b.iter(|| black_box(alloc.allocate(black_box(&demand)).unwrap())));
    g.bench_function("6_sample_phi_and_v2", |b| {
        b.iter(|| black_box((quat::phi_quat(black_box(&s.q), &q_d), attitude.lyapunov(&s.q, &s.w, &q_d))))
    });
    g.bench_function("7_disturbances", |b| {
        b.iter(|| {
            force.step(&mut rng);
            torque.step(&mut rng);
            black_box((force.value, torque.value))
        })
    });
    g.bench_function("8_plant_rk4_with_rotor_lag", |b| {
        b.iter(|| {
            let mut st = s;
            plant.step_with_decay(&mut st, black_box(&target), h, decay, &force.value, &torque.value);
            black_box(st)
        })
    });
    g.finish();

    // The "draw noise in batches": a step's 12 Gaussian draws (gyro,
    // Euler angles, force, torque) one at a time from the run's generator, as
    // the loop draws them, against the same 12 values taken from a block of
    // 64 drawn ahead in one loop. Measured side by side: no gain (performance.md).
    let mut g = c.benchmark_group("gaussian_draws_12");
    let mut rng = Xoshiro256PlusPlus::seed_from_u64(7);
    g.bench_function("one_at_a_time", |b| {
        b.iter(|| {
            let mut x = [0.0; 12];
            for v in &mut x {
                *v = rng.sample(StandardNormal);
            }
            black_box(x)
        })
    });
    let mut block = DrawnAhead { rng: Xoshiro256PlusPlus::seed_from_u64(7), values: [0.0; 64], next: 64 };
    g.bench_function("from_a_block_of_64", |b| {
        b.iter(|| {
            let mut x = [0.0; 12];
            for v in &mut x {
                *v = block.draw();
            }
            black_box(x)
        })
    });
    g.finish();
}

/// Standard normal draws made 64 at a time, handed out in the order drawn
/// (the same sequence as drawing one at a time).
struct DrawnAhead {
    rng: Xoshiro256PlusPlus,
    values: [f64; 64],
    next: usize,
}

impl DrawnAhead {
    fn draw(&mut self) -> f64 {
        if self.next == self.values.len() {
            for v in &mut self.values {
                *v = self.rng.sample(StandardNormal);
            }
            self.next = 0;
        }
        self.next += 1;
        self.values[self.next - 1]
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);

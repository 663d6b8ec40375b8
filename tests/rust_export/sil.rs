//! Software in the loop for the no_std Rust export (`quadstep export --lang
//! rust`): the exported crate, built for the host, answers one control step
//! per line on stdin, in the protocol of tests/c/sil.c (tests/export.rs flies
//! quadstep's plant with it). `controller` is the exported crate; `sil64` and
//! `sil32` run it in f64 and f32. Features name the law's interface: `se3`
//! (gains k_r, k_w), `stateful` (PX4, INDI: a law with memory that flies its
//! own parameters and takes each step's time), `indi` (it reads rotor speeds),
//! `lag` (the lag-aware law: a torque rate, allocated as a wrench rate).

use std::io::{BufRead, Write};

use controller::{AttitudeInput, LawParams, PositionParams, Real};

fn of<T: Real>(x: f64) -> T {
    T::of(x)
}

fn put<T: Real>(out: &mut impl Write, x: &[T]) {
    for v in x {
        let _ = write!(out, " {:?}", v.to_f64());
    }
}

/// Reads whitespace-separated numbers from stdin, line by line.
struct Input {
    buf: Vec<f64>,
    lines: std::io::Lines<std::io::StdinLock<'static>>,
}

impl Input {
    fn next(&mut self) -> Option<f64> {
        while self.buf.is_empty() {
            let line = self.lines.next()?.ok()?;
            self.buf = line.split_whitespace().rev().filter_map(|t| t.parse().ok()).collect();
        }
        self.buf.pop()
    }

    fn take<T: Real, const N: usize>(&mut self) -> Option<[T; N]> {
        let mut a = [T::zero(); N];
        for v in a.iter_mut() {
            *v = of(self.next()?);
        }
        Some(a)
    }
}

fn status(e: &controller::Error) -> u8 {
    match e {
        controller::Error::Params => 2,
        controller::Error::NonFinite => 3,
        controller::Error::NotUnit => 4,
        controller::Error::NoFeedForward => 5,
        controller::Error::Dt => 7,
        controller::Error::Speed => 9,
        _ => 6,
    }
}

/// One attitude step's answer: `status tau[3]`.
fn answer<T: Real>(out: &mut impl Write, result: Result<[T; 3], controller::Error>) {
    match result {
        Ok(t) => {
            let _ = write!(out, "0");
            put(out, &t);
        }
        Err(e) => {
            let _ = write!(out, "{} 0 0 0", status(&e));
        }
    }
    let _ = writeln!(out);
    let _ = out.flush();
}

/// The harness over `T`: `attitude`, `position` or `allocate`.
pub fn run<T: Real>() -> std::process::ExitCode {
    let mode = std::env::args().nth(1).unwrap_or_default();
    let mut input = Input { buf: Vec::new(), lines: std::io::stdin().lock().lines() };
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    match mode.as_str() {
        #[cfg(feature = "lag")]
        "attitude" => {
            // The lag-aware law: parameters k5 k6 k7 gamma tau_m dt j[6]; per step the attitude
            // input and rotor_speeds[4]; the answer status nu[3] tau_des[3].
            let i = LawParams::<T>::exported();
            put(&mut out, &[i.k5, i.k6, i.k7, i.gamma, i.tau_m, i.dt]);
            put(&mut out, &i.j);
            let _ = writeln!(out);
            let _ = out.flush();
            let Some(g) = input.take::<T, 6>() else { return 2.into() };
            let Some(j) = input.take::<T, 6>() else { return 2.into() };
            let p = LawParams { k5: g[0], k6: g[1], k7: g[2], gamma: g[3], tau_m: g[4], dt: g[5], j };
            let Ok(law) = controller::Law::new(p) else { return 3.into() };
            loop {
                let Some(has) = input.next() else { return 0.into() };
                let (Some(q_b), Some(w), Some(q_d), Some(w_d), Some(w_d_dot), Some(om)) =
                    (input.take(), input.take(), input.take(), input.take(), input.take(), input.take::<T, 4>())
                else {
                    return 2.into();
                };
                let rates = (has != 0.0).then_some((w_d, w_d_dot));
                match law.torque_rate(&AttitudeInput { q_b, w, q_d, rates }, &om) {
                    Ok((nu, tau_des)) => {
                        let _ = write!(out, "0");
                        put(&mut out, &nu);
                        put(&mut out, &tau_des);
                    }
                    Err(e) => {
                        let _ = write!(out, "{} 0 0 0 0 0 0", status(&e));
                    }
                }
                let _ = writeln!(out);
                let _ = out.flush();
            }
        }
        #[cfg(feature = "lag")]
        "allocate-rate" => {
            // Per step rate[4] rotor_speeds[4] tau_eff; the answer status targets[4] rate[4] saturated.
            let Ok(mut c) = controller::Controller::<T>::new() else { return 3.into() };
            let _ = writeln!(out, "4");
            let _ = out.flush();
            loop {
                let Some(r0) = input.next() else { return 0.into() };
                let (Some([r1, r2, r3]), Some(om), Some(tau_eff)) = (input.take::<T, 3>(), input.take::<T, 4>(), input.next())
                else {
                    return 2.into();
                };
                match c.allocate_rate(&[of(r0), r1, r2, r3], &om, of(tau_eff)) {
                    Ok(a) => {
                        let _ = write!(out, "0");
                        put(&mut out, &a.targets.as_slice()[..4]);
                        put(&mut out, a.rate.as_slice());
                        let _ = write!(out, " {}", u8::from(a.saturated));
                    }
                    Err(e) => {
                        let _ = write!(out, "{} 0 0 0 0 0 0 0 0 0", status(&e));
                    }
                }
                let _ = writeln!(out);
                let _ = out.flush();
            }
        }
        #[cfg(not(any(feature = "stateful", feature = "lag")))]
        "attitude" => {
            let init = LawParams::<T>::exported();
            #[cfg(feature = "se3")]
            let (a, b) = (init.k_r, init.k_w);
            #[cfg(not(feature = "se3"))]
            let (a, b) = (init.k5, init.k6);
            let _ = write!(out, "{:?} {:?}", a.to_f64(), b.to_f64());
            put(&mut out, &init.j);
            let _ = writeln!(out);
            let _ = out.flush();
            let Some([a, b]) = input.take::<T, 2>() else { return 2.into() };
            let Some(j) = input.take::<T, 6>() else { return 2.into() };
            #[cfg(feature = "se3")]
            let p = LawParams { k_r: a, k_w: b, j };
            #[cfg(not(feature = "se3"))]
            let p = LawParams { k5: a, k6: b, j };
            loop {
                let Some(has) = input.next() else { return 0.into() };
                let (Some(q_b), Some(w), Some(q_d), Some(w_d), Some(w_d_dot)) =
                    (input.take(), input.take(), input.take(), input.take(), input.take())
                else {
                    return 2.into();
                };
                let rates = (has != 0.0).then_some((w_d, w_d_dot));
                answer(&mut out, controller::torque(&p, &AttitudeInput { q_b, w, q_d, rates }));
            }
        }
        #[cfg(feature = "stateful")]
        "attitude" => {
            // A law with memory flies its own parameters; per step it reads the step's time
            // t and forms dt = t - t_last in f64, as the workbench's law forms it.
            let Ok(mut law) = controller::Law::<T>::new(LawParams::exported()) else { return 3.into() };
            let _ = writeln!(out, "0");
            let _ = out.flush();
            let mut last: Option<f64> = None;
            loop {
                let Some(t) = input.next() else { return 0.into() };
                let (Some(has), Some(q_b), Some(w), Some(q_d), Some(w_d), Some(w_d_dot), Some(om)) = (
                    input.next(),
                    input.take(),
                    input.take(),
                    input.take(),
                    input.take::<T, 3>(),
                    input.take::<T, 3>(),
                    input.take::<T, 4>(),
                ) else {
                    return 2.into();
                };
                let dt = of::<T>(last.map_or(0.0, |t0| t - t0));
                last = Some(t);
                let rates = (has != 0.0).then_some((w_d, w_d_dot));
                let input = AttitudeInput { q_b, w, q_d, rates };
                #[cfg(feature = "indi")]
                let result = law.torque(&input, &om, dt);
                #[cfg(not(feature = "indi"))]
                let result = {
                    let _ = om;
                    law.torque(&input, dt)
                };
                answer(&mut out, result);
            }
        }
        "position" => {
            let i = PositionParams::<T>::exported();
            let init = [i.k1, i.k2, i.k3, i.k4, i.f_min, i.f_max, i.sin_phi_max, i.cos_phi_max];
            put(&mut out, &init);
            put(&mut out, &i.q_psi);
            put(&mut out, &[i.mass, i.g]);
            let _ = writeln!(out);
            let _ = out.flush();
            let Some(a) = input.take::<T, 8>() else { return 2.into() };
            let Some(q_psi) = input.take::<T, 4>() else { return 2.into() };
            let Some([mass, g]) = input.take::<T, 2>() else { return 2.into() };
            let p = PositionParams {
                k1: a[0],
                k2: a[1],
                k3: a[2],
                k4: a[3],
                f_min: a[4],
                f_max: a[5],
                sin_phi_max: a[6],
                cos_phi_max: a[7],
                q_psi,
                mass,
                g,
            };
            loop {
                let Some(r0) = input.next() else { return 0.into() };
                let (Some([r1, r2]), Some(v), Some(r_d)) = (input.take::<T, 2>(), input.take(), input.take()) else {
                    return 2.into();
                };
                match controller::position_command(&p, &[of(r0), r1, r2], &v, &r_d) {
                    Ok(c) => {
                        let _ = write!(out, "0");
                        put(&mut out, &[c.f]);
                        put(&mut out, &c.n);
                        put(&mut out, &c.q_d);
                        let _ = write!(out, " {} {}", u8::from(c.thrust_limited), u8::from(c.tilt_limited));
                    }
                    Err(e) => {
                        let _ = write!(out, "{} 0 0 0 0 0 0 0 0 0 0", status(&e));
                    }
                }
                let _ = writeln!(out);
                let _ = out.flush();
            }
        }
        "allocate" => {
            let Ok(mut c) = controller::Controller::<T>::new() else { return 3.into() };
            let _ = writeln!(out, "4");
            let _ = out.flush();
            loop {
                let Some(f) = input.next() else { return 0.into() };
                let Some(tau) = input.take::<T, 3>() else { return 2.into() };
                match c.allocate(of(f), &tau) {
                    Ok(a) => {
                        let g = a.gave_way();
                        let bits = u8::from(g.thrust) | u8::from(g.roll) << 1 | u8::from(g.pitch) << 2 | u8::from(g.yaw) << 3;
                        let _ = write!(out, "0");
                        put(&mut out, &a.speeds.as_slice()[..4]);
                        put(&mut out, a.wrench.as_slice());
                        // The Rust solver does not report whether it left its first method.
                        let _ = write!(out, " {bits} {} {} 0", a.rotors_at_min, a.rotors_at_max);
                    }
                    Err(e) => {
                        let _ = write!(out, "{} 0 0 0 0 0 0 0 0 0 0 0 0", status(&e));
                    }
                }
                let _ = writeln!(out);
                let _ = out.flush();
            }
        }
        #[cfg(feature = "lag")]
        "step-check" => {
            // Controller::step against its stages (position loop, torque rate, the thrust rate
            // of the measured rotor speeds, the rate allocator) on 500 states near and far.
            let Ok(mut c) = controller::Controller::<T>::new() else { return 3.into() };
            let Ok(g) = controller::geometry() else { return 3.into() };
            let m = controller::quadstep_alloc::MixerMatrix::<T>::from_fn(|i, j| of(g.mixer()[(i, j)]));
            let mut s = 0x853c_49e6_748f_ea9bu64;
            let mut u = move || {
                s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                (s >> 11) as f64 / 9_007_199_254_740_992.0 - 0.5
            };
            let mut saturated = 0;
            for k in 0..500 {
                let far = if k % 2 == 1 { 1.0 } else { 0.02 };
                let v = [u() * far, u() * far, u() * 0.4 * far, 1.0];
                let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]).sqrt();
                let state = controller::State {
                    q_b: [of::<T>(v[0] / n), of(v[1] / n), of(v[2] / n), of(v[3] / n)],
                    w: [of(u() * 6.0 * far), of(u() * 6.0 * far), of(u() * 2.0 * far)],
                    r: [of(u() * 4.0 * far), of(u() * 4.0 * far), of(1.0 + u() * 4.0 * far)],
                    v: [of(u() * far), of(u() * far), of(u() * far)],
                };
                let om: [T; 4] = [of(750.0 + 400.0 * u()), of(750.0 + 400.0 * u()), of(750.0 + 400.0 * u()), of(750.0 + 400.0 * u())];
                let r_d = [T::zero(), T::zero(), T::one()];
                let Ok(o) = c.step(&state, &om, &r_d) else {
                    println!("step {k} refused");
                    return 1.into();
                };
                let Ok(p) = controller::position_command(&c.position, &state.r, &state.v, &r_d) else { return 1.into() };
                let input = AttitudeInput { q_b: state.q_b, w: state.w, q_d: p.q_d, rates: None };
                let Ok((nu, tau)) = c.law.torque_rate(&input, &om) else { return 1.into() };
                let mut o2 = controller::quadstep_alloc::RotorVector::<T>::zeros();
                for i in 0..4 {
                    o2[i] = om[i] * om[i];
                }
                let tau_eff = c.law.params().tau_eff();
                let f_r = (m * o2)[0];
                let Ok(a) = c.allocate_rate(&[(p.f - f_r) / tau_eff, nu[0], nu[1], nu[2]], &om, tau_eff) else {
                    return 1.into();
                };
                if o.position != p || o.tau != tau || o.torque_rate != nu || o.allocation != a {
                    println!("step {k}: Controller::step is not its stages");
                    return 1.into();
                }
                // Rotors turn one way: a negative measured speed is refused by every stage.
                let mut neg = om;
                neg[k % 4] = -neg[k % 4];
                let rate = [(p.f - f_r) / tau_eff, nu[0], nu[1], nu[2]];
                let refused = (c.law.torque_rate(&input, &neg), c.allocate_rate(&rate, &neg, tau_eff), c.step(&state, &neg, &r_d));
                if refused != (Err(controller::Error::Speed), Err(controller::Error::Speed), Err(controller::Error::Speed)) {
                    println!("step {k}: a negative rotor speed was not refused: {refused:?}");
                    return 1.into();
                }
                // The rate allocator refuses as the C export does, in its order: a non-finite
                // input before a negative speed, and a tau_eff not > 0 as a parameter.
                let nan = [rate[0], of::<T>(f64::NAN), rate[2], rate[3]];
                let refused = (c.allocate_rate(&nan, &neg, tau_eff), c.allocate_rate(&rate, &om, T::zero()));
                if refused != (Err(controller::Error::NonFinite), Err(controller::Error::Params)) {
                    println!("step {k}: the rate allocator's refusals are not the C export's: {refused:?}");
                    return 1.into();
                }
                saturated += usize::from(a.saturated);
            }
            // The step's tau_eff, for the test to hold to the simulator's.
            println!(
                "ok: 500 steps equal their stages, {saturated} saturated; tau_eff {:?}",
                c.law.params().tau_eff().to_f64()
            );
            0.into()
        }
        #[cfg(not(feature = "lag"))]
        "step-check" => {
            // Controller::step against its three stages on 500 states near and far from
            // the reference (attitudes within about 55 deg of level, rates to 3 rad/s).
            let Ok(mut c) = controller::Controller::<T>::new() else { return 3.into() };
            let mut s = 0x853c_49e6_748f_ea9bu64;
            let mut u = move || {
                s = s.wrapping_mul(6_364_136_223_846_793_005).wrapping_add(1_442_695_040_888_963_407);
                (s >> 11) as f64 / 9_007_199_254_740_992.0 - 0.5
            };
            let mut saturated = 0;
            for k in 0..500 {
                // Even steps near hover (the demand met), odd ones far (saturated).
                let far = if k % 2 == 1 { 1.0 } else { 0.02 };
                let v = [u() * far, u() * far, u() * 0.4 * far, 1.0];
                let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2] + v[3] * v[3]).sqrt();
                let q_b = [of::<T>(v[0] / n), of(v[1] / n), of(v[2] / n), of(v[3] / n)];
                let state = controller::State {
                    q_b,
                    w: [of(u() * 6.0 * far), of(u() * 6.0 * far), of(u() * 2.0 * far)],
                    r: [of(u() * 4.0 * far), of(u() * 4.0 * far), of(1.0 + u() * 4.0 * far)],
                    v: [of(u() * far), of(u() * far), of(u() * far)],
                };
                let r_d = [T::zero(), T::zero(), T::one()];
                let Ok(p) = controller::position_command(&c.position, &state.r, &state.v, &r_d) else { return 1.into() };
                let input = AttitudeInput { q_b: state.q_b, w: state.w, q_d: p.q_d, rates: None };
                // The stages: a law with memory steps a copy of it, which must then equal the controller's.
                #[cfg(not(feature = "stateful"))]
                let (o, t) = (c.step(&state, &r_d), controller::torque(&c.law, &input));
                #[cfg(feature = "stateful")]
                let dt = of::<T>(1e-3 * (1.0 + (k % 3) as f64));
                #[cfg(all(feature = "stateful", not(feature = "indi")))]
                let (mut law, o) = (c.law, c.step(&state, dt, &r_d));
                #[cfg(all(feature = "stateful", not(feature = "indi")))]
                let t = law.torque(&input, dt);
                #[cfg(feature = "indi")]
                let om = [of::<T>(600.0 + 300.0 * u()), of(600.0 + 300.0 * u()), of(600.0 + 300.0 * u()), of(600.0 + 300.0 * u())];
                #[cfg(feature = "indi")]
                let (mut law, o) = (c.law, c.step(&state, &om, dt, &r_d));
                #[cfg(feature = "indi")]
                let t = law.torque(&input, &om, dt);
                let (Ok(o), Ok(t)) = (o, t) else {
                    println!("step {k} refused");
                    return 1.into();
                };
                let Ok(a) = c.allocate(p.f, &t) else { return 1.into() };
                if o.position != p || o.tau != t || o.allocation != a {
                    println!("step {k}: Controller::step is not its three stages");
                    return 1.into();
                }
                #[cfg(feature = "stateful")]
                {
                    if law != c.law {
                        println!("step {k}: Controller::step left the law's memory other than its stage did");
                        return 1.into();
                    }
                    // A refused step (dt = 0 after the first) leaves the memory as it was.
                    #[cfg(feature = "indi")]
                    let refused = c.law.torque(&input, &om, T::zero());
                    #[cfg(not(feature = "indi"))]
                    let refused = c.law.torque(&input, T::zero());
                    if refused != Err(controller::Error::Dt) || law != c.law {
                        println!("step {k}: dt = 0 was not refused, or the refusal moved the memory");
                        return 1.into();
                    }
                    // A step refused after the law has run (its torque not finite: a rate whose
                    // difference overflows; INDI, rotor speeds whose squares do) leaves it too.
                    let big = T::max_value().unwrap_or(T::one()) * T::of(0.5);
                    let mut wild = input;
                    wild.w[0] = big;
                    #[cfg(feature = "indi")]
                    let refused = {
                        let huge = [big.sqrt() * T::of(2.0); 4];
                        (c.law.torque(&wild, &om, dt), c.law.torque(&input, &huge, dt))
                    };
                    #[cfg(not(feature = "indi"))]
                    let refused = (c.law.torque(&wild, dt), Err::<[T; 3], _>(controller::Error::Range));
                    if refused != (Err(controller::Error::Range), Err(controller::Error::Range)) || law != c.law {
                        println!("step {k}: a non-finite torque was not refused, or the refusal moved the memory: {refused:?}");
                        return 1.into();
                    }
                    // A negative measured rotor speed is refused before the law runs.
                    #[cfg(feature = "indi")]
                    {
                        let mut neg = om;
                        neg[k % 4] = -neg[k % 4] - T::one();
                        let refused = c.law.torque(&input, &neg, dt);
                        if refused != Err(controller::Error::Speed) || law != c.law {
                            println!("step {k}: a negative rotor speed was not refused, or the refusal moved the memory: {refused:?}");
                            return 1.into();
                        }
                    }
                }
                saturated += usize::from(a.status != controller::AllocStatus::Exact);
            }
            println!("ok: 500 steps equal their stages, {saturated} saturated");
            0.into()
        }
        _ => {
            eprintln!("usage: sil attitude|position|allocate|step-check");
            2.into()
        }
    }
}

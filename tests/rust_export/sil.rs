//! Software in the loop for the no_std Rust export (`quadstep export --lang
//! rust`): the exported crate, built for the host, answers one control step
//! per line on stdin, in the protocol of tests/c/sil.c (tests/export.rs flies
//! quadstep's plant with it). `controller` is the exported crate; `sil64` and
//! `sil32` run it in f64 and f32.

use std::io::{BufRead, Write};

use controller::{AttitudeInput, LawParams, PositionParams, Real, torque};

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
        _ => 6,
    }
}

/// The harness over `T`: `attitude`, `position` or `allocate`.
pub fn run<T: Real>() -> std::process::ExitCode {
    let mode = std::env::args().nth(1).unwrap_or_default();
    let mut input = Input { buf: Vec::new(), lines: std::io::stdin().lock().lines() };
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    match mode.as_str() {
        "attitude" => {
            let init = LawParams::<T>::exported();
            let _ = write!(out, "{:?} {:?}", init.k5.to_f64(), init.k6.to_f64());
            put(&mut out, &init.j);
            let _ = writeln!(out);
            let _ = out.flush();
            let Some([k5, k6]) = input.take::<T, 2>() else { return 2.into() };
            let Some(j) = input.take::<T, 6>() else { return 2.into() };
            let p = LawParams { k5, k6, j };
            loop {
                let Some(has) = input.next() else { return 0.into() };
                let (Some(q_b), Some(w), Some(q_d), Some(w_d), Some(w_d_dot)) =
                    (input.take(), input.take(), input.take(), input.take(), input.take())
                else {
                    return 2.into();
                };
                let rates = (has != 0.0).then_some((w_d, w_d_dot));
                match torque(&p, &AttitudeInput { q_b, w, q_d, rates }) {
                    Ok(t) => {
                        let _ = write!(out, "0");
                        put(&mut out, &t);
                    }
                    Err(e) => {
                        let _ = write!(out, "{} 0 0 0", status(&e));
                    }
                }
                let _ = writeln!(out);
                let _ = out.flush();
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
        _ => {
            eprintln!("usage: sil attitude|position|allocate");
            2.into()
        }
    }
}

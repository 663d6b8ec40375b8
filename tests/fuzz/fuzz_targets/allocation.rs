//! Arbitrary demands (any f64 bit pattern) for every allocator on the paper's
//! vehicle: a demand is either refused with an error or allocated to speeds
//! inside the limits with a finite wrench. Nothing may panic.
#![no_main]

use std::sync::{Mutex, OnceLock};

use libfuzzer_sys::fuzz_target;
use quadstep::allocation::{Allocator, AllocatorKind, Wrench};
use quadstep::params::Scenario;

/// The paper's vehicle and one allocator of each kind, built once.
struct Setup {
    limits: (f64, f64),
    n: usize,
    allocators: Vec<(AllocatorKind, Allocator)>,
}

fn setup() -> &'static Mutex<Setup> {
    static SETUP: OnceLock<Mutex<Setup>> = OnceLock::new();
    SETUP.get_or_init(|| {
        let sc = Scenario::paper();
        let (v, a) = (sc.vehicle(), sc.allocation());
        let allocators = AllocatorKind::ALL
            .into_iter()
            .map(|k| match Allocator::new(k, &v.geometry, a.weights, a.regularization, v.speed_min, v.speed_max) {
                Ok(x) => (k, x),
                Err(e) => panic!("the paper's allocator {k:?} must build: {e}"),
            })
            .collect();
        Mutex::new(Setup { limits: (v.speed_min, v.speed_max), n: v.geometry.len(), allocators })
    })
}

fuzz_target!(|data: &[u8]| {
    if data.len() < 32 {
        return;
    }
    let f = |k: usize| f64::from_le_bytes(data[8 * k..8 * k + 8].try_into().unwrap_or([0; 8]));
    let d = Wrench::new(f(0), f(1), f(2), f(3));
    let mut guard = match setup().lock() {
        Ok(g) => g,
        Err(p) => p.into_inner(),
    };
    let Setup { limits: (lo, hi), n, allocators } = &mut *guard;
    for (kind, alloc) in allocators.iter_mut() {
        if let Ok(r) = alloc.allocate(&d) {
            for i in 0..*n {
                assert!(r.speeds[i] >= *lo && r.speeds[i] <= *hi, "{kind:?} {d:?}: {r:?}");
            }
            assert!(r.wrench.iter().all(|x| x.is_finite()), "{kind:?} {d:?}: {r:?}");
        }
    }
});

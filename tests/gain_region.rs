//! The gain-region sweep on a small grid: the corrected law recovers from the
//! heading-180 initial conditions where the paper law fails for every gain,
//! and more motor lag never enlarges the linearly stable region.

use quadstep::control::LawKind;
use quadstep::params::Scenario;
use quadstep::study::gain_region::{initial_conditions, sweep};

fn small() -> Scenario {
    Scenario::paper()
        .edit("a 3 x 3 grid", |f| {
            let g = f.gain_region.as_mut().expect("the paper scenario has a [gain_region] table");
            (g.k5_range, g.k6_range, g.k5_points, g.k6_points, g.horizon) = ([6.0, 24.0], [2.0, 8.0], 3, 3, 3.0);
        })
        .unwrap()
}

#[test]
fn heading_180_separates_the_laws() {
    let sc = small();
    let ics = initial_conditions(8, sc.gain_region().seed);
    let psi180: u64 = ics.iter().enumerate().filter(|(_, ic)| ic.psi_deg == 180.0).fold(0, |m, (i, _)| m | (1 << i));
    assert_ne!(psi180, 0);
    let paper = sweep(&sc, &LawKind::Paper, 0.02, &|| {}).unwrap();
    let corrected = sweep(&sc, &LawKind::Corrected, 0.02, &|| {}).unwrap();
    for (p, c) in paper.cells.iter().zip(&corrected.cells) {
        assert_eq!(p.converged_mask & psi180, 0, "paper law converged at psi = 180 deg with k5 {}, k6 {}", p.k5, p.k6);
        assert_eq!(p.linear_stable, c.linear_stable, "same hover linearisation");
    }
    // The centre cell is the paper's gains (12, 4): there the corrected law
    // recovers from both heading-180 initial conditions within the horizon.
    let centre = &corrected.cells[4];
    assert!((centre.k5 - 12.0).abs() < 1e-9 && (centre.k6 - 4.0).abs() < 1e-9);
    assert_eq!(centre.converged_mask & psi180, psi180, "corrected law at the paper's gains, psi = 180 deg");
}

#[test]
fn more_lag_never_grows_the_linear_region() {
    let sc = small();
    let j = sc.vehicle().inertia.symmetric_eigenvalues();
    let mut prev = usize::MAX;
    for tau in [0.0, 0.01, 0.02, 0.05, 0.1, 0.2] {
        let mut n = 0;
        for k5 in quadstep::study::gain_region::log_grid(1.0, 150.0, 20) {
            for k6 in quadstep::study::gain_region::log_grid(0.3, 50.0, 20) {
                n += usize::from(quadstep::study::linear::analyse([j[0], j[1], j[2]], k5, k6, tau, 1e-3).stable());
            }
        }
        assert!(n <= prev, "tau_m = {tau}: {n} stable cells, more than {prev} at less lag");
        prev = n;
    }
}

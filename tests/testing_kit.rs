//! The property-testing kit (`quadstep::testing`) tested on what it claims:
//! its demands inside the attainable set are met exactly and its saturating
//! ones are not; its level-set cases lie inside the level; its space points
//! lie inside the space; `requirements_hold` passes the paper's nominal
//! mission and names the requirement that a too-strict spec breaks.

use proptest::prelude::*;
use quadstep::allocation::{ExactSolver, QpData, RotorGeometry, TorqueBounds};
use quadstep::control::LawKind;
use quadstep::params::Scenario;
use quadstep::spec::SpecSet;
use quadstep::study::verify::Problem;
use quadstep::testing::{check, strategy};

fn qp() -> QpData {
    let g = RotorGeometry::plus(0.277, 1.57e-5, 7.6e-6).unwrap();
    QpData::new(&g, [10.0, 100.0, 100.0, 1.0], 1e-9, 0.0, 733.0).unwrap().with_torque_bounds(TorqueBounds::ZeroToDemand)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn demands_inside_are_met_and_saturating_ones_are_not(inside in strategy::demand_inside(&qp()), outside in strategy::demand_saturating(&qp(), 2.0)) {
        let mut solver = ExactSolver::from_qp(qp()).unwrap();
        let met = solver.allocate(&inside).unwrap();
        prop_assert!(met.gave_way().none(), "{inside:?} gave way: {:?}", met.wrench);
        let short = solver.allocate(&outside).unwrap();
        prop_assert!(!short.gave_way().none(), "{outside:?} was met");
    }

    #[test]
    fn level_set_cases_lie_inside_the_level(
        case in strategy::within_level(
            |c| quadstep::control::BackstepLaw::v2(&quadstep::control::CorrectedLaw::new(10.0, 2.0, &nalgebra::Matrix3::from_diagonal_element(0.02)), &c.q_b, &c.w, &c.q_d),
            0.5,
            2.0,
        )
    ) {
        let law = quadstep::control::CorrectedLaw::new(10.0, 2.0, &nalgebra::Matrix3::from_diagonal_element(0.02));
        prop_assert!(quadstep::control::BackstepLaw::v2(&law, &case.q_b, &case.w, &case.q_d) <= 0.5);
        prop_assert!(case.q_b.dot(&case.q_d) >= 0.0);
    }

    #[test]
    fn space_points_lie_inside_the_space(point in strategy::space_point(&SpecSet::paper().unwrap().space)) {
        let space = SpecSet::paper().unwrap().space;
        prop_assert_eq!(point.values.len(), space.ranges.len());
        for ((dim, v), r) in point.values.iter().zip(&space.ranges) {
            prop_assert!(*dim == r.dim && *v >= r.lo && *v <= r.hi, "{point}");
        }
    }
}

#[test]
fn requirements_hold_passes_the_nominal_mission_and_names_what_breaks() {
    let scenario = Scenario::paper();
    let specs = SpecSet::paper().unwrap();
    let nominal = Problem::new(&scenario, &specs, LawKind::Corrected).nominal_point();
    check::requirements_hold(&scenario, &specs, LawKind::Corrected, &nominal)
        .expect("the paper's nominal mission meets its spec");
    let strict = SpecSet::from_toml_str(
        "[[requirement]]\nname = \"level\"\nformula = \"always tilt < 0.001\"\ndescription = \"never tilt\"\n",
        "<test>",
    )
    .unwrap();
    let point = quadstep::spec::space::Point { values: vec![] };
    let err = check::requirements_hold(&scenario, &strict, LawKind::Corrected, &point).expect_err("a mission tilts");
    assert!(err.to_string().contains("broken level (robustness"), "{err}");
}

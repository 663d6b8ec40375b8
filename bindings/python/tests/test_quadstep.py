"""The Python package against what the Rust library guarantees.

Run by tests/python_package.rs (the repository's test command), which
installs the package with pip into target/python-venv first.
"""
import math
import threading

import numpy as np
import pytest

import quadstep

RPM = math.pi / 30.0
WMAX = 7000.0 * RPM
HOVER = 11.772  # N, the paper's vehicle: 1.2 kg at g = 9.81


def paper():
    return quadstep.Allocator.plus(0.277, 1.57e-5, 7.6e-6, WMAX)


def test_attainable_demands_are_met_exactly_and_saturating_ones_say_which_axes_gave_way():
    a = paper()
    r = a.allocate([[HOVER, 0.1, -0.05, 0.01], [40.0, 0.0, 0.0, 1.0]])
    assert r["speeds"].shape == (2, 4) and r["wrench"].shape == (2, 4)
    assert r["exact"].tolist() == [True, False]
    # Met to the status tolerance: 1e-6 of each axis' full scale.
    assert (np.abs(r["wrench"][0] - [HOVER, 0.1, -0.05, 0.01]) <= 1e-6 * a.axis_scale).all()
    # 40 N is beyond the 33.8 N all rotors give: thrust gives way, and every rotor sits at full speed.
    assert r["gave_way"][1].tolist()[0] is True
    assert r["at_max"][1].all()
    np.testing.assert_allclose(r["speeds"][1], WMAX)
    assert ((r["speeds"] >= 0.0) & (r["speeds"] <= WMAX + 1e-9)).all()


def test_a_batch_is_the_same_as_one_demand_at_a_time():
    a = paper()
    rng = np.random.default_rng(7)
    d = np.column_stack([rng.uniform(0, 45, 500), rng.uniform(-4, 4, (500, 2)), rng.uniform(-10, 10, 500)])
    batch = a.allocate(d)
    for i in range(0, 500, 37):
        one = a.allocate(d[i])
        for key in ("speeds", "wrench", "gave_way", "at_min", "at_max"):
            np.testing.assert_array_equal(one[key][0], batch[key][i])


def test_no_torque_axis_is_reversed_or_enlarged_by_default():
    a, wls = paper(), quadstep.Allocator.plus(0.277, 1.57e-5, 7.6e-6, WMAX, objective="wls")
    rng = np.random.default_rng(11)
    d = np.column_stack([rng.uniform(2, 30, 2000), rng.uniform(-4, 4, (2000, 2)), rng.uniform(-6, 6, 2000)])

    def faults(r):
        w, tol = r["wrench"][:, 1:], 1e-6 * a.axis_scale[1:] * (1 + 1e-9) + 1e-12
        gave = np.abs(w - d[:, 1:]) > tol
        outside = (w < np.minimum(d[:, 1:], 0) - tol) | (w > np.maximum(d[:, 1:], 0) + tol)
        return int((gave & outside).any(axis=1).sum())

    assert faults(a.allocate(d)) == 0
    assert faults(wls.allocate(d)) > 100, "the unbounded objective does reverse or enlarge"
    with pytest.raises(ValueError, match="objective"):
        quadstep.Allocator.plus(0.277, 1.57e-5, 7.6e-6, WMAX, objective="fast")


def test_a_quadrotor_with_a_rotor_out_keeps_torques_or_gives_up_yaw():
    out = ([WMAX, 0.0, WMAX, WMAX], [0.0, 0.0, 0.0, 0.0])
    # The default invents no torque: on a + quadrotor with a rotor out only zero speeds give zero torque.
    b = quadstep.Allocator.plus(0.277, 1.57e-5, 7.6e-6, out[0], speed_min=out[1])
    r = b.allocate([HOVER, 0.0, 0.0, 0.0])
    assert r["gave_way"][0].tolist() == [True, False, False, False]
    a = quadstep.Allocator.plus(0.277, 1.57e-5, 7.6e-6, out[0], speed_min=out[1], objective="wls")
    r = a.allocate([HOVER, 0.0, 0.0, 0.0])
    assert r["speeds"][0, 1] == 0.0
    assert r["at_min"][0, 1] and r["at_max"][0, 1], "a failed rotor sits at both limits"
    assert r["gave_way"][0, 3], "the status names yaw"
    # Yaw carries most of the loss (relative to each axis' full scale).
    e = np.abs(r["wrench"][0] - [HOVER, 0.0, 0.0, 0.0]) / a.axis_scale
    assert e[3] > 5.0 * e[:3].max(), e


def test_a_hexacopter_from_its_geometry():
    n = 6
    ang = 2 * np.pi * np.arange(n) / n
    pos = np.column_stack([0.277 * np.cos(ang), 0.277 * np.sin(ang), np.zeros(n)])
    a = quadstep.Allocator(pos, ["cw", "ccw"] * 3, 1.57e-5, 7.6e-6, WMAX)
    assert a.n_rotors == 6
    r = a.allocate([HOVER, 0.2, 0.0, 0.0])
    assert r["exact"][0] and r["speeds"].shape == (1, 6)


@pytest.mark.parametrize(
    "demand, words",
    [
        ([HOVER, float("nan"), 0, 0], ["row 0", "tau_x", "finite"]),
        ([-1.0, 0, 0, 0], ["row 0", "thrust", ">= 0"]),
        ([1e12, 0, 0, 0], ["row 0", "at most"]),
    ],
)
def test_bad_demands_raise_value_error_naming_the_row_and_what_is_allowed(demand, words):
    with pytest.raises(ValueError) as e:
        paper().allocate([[HOVER, 0, 0, 0], demand][1:])
    for w in words:
        assert w in str(e.value)


def test_bad_shapes_and_settings_are_refused():
    with pytest.raises(ValueError, match=r"\(N, 4\)"):
        paper().allocate(np.zeros((3, 3)))
    with pytest.raises(ValueError, match="spins"):
        quadstep.Allocator(np.zeros((4, 3)), ["cw", "ccw", "up", "ccw"], 1e-5, 1e-6, WMAX)
    with pytest.raises(ValueError, match="weight_roll"):
        quadstep.Allocator.plus(0.277, 1.57e-5, 7.6e-6, WMAX, weights=(1.0, -1.0, 1.0, 1.0))
    with pytest.raises(ValueError, match="degenerate"):
        line = np.array([[1.0, 0, 0], [0.5, 0, 0], [-0.5, 0, 0], [-1.0, 0, 0]])
        quadstep.Allocator(line, ["cw", "ccw", "cw", "ccw"], 1.57e-5, 7.6e-6, WMAX)


def test_the_batch_releases_the_gil():
    # While one thread allocates a large batch, another thread keeps running Python code.
    a = paper()
    d = np.tile([[HOVER, 0.1, 0.0, 0.0], [40.0, 2.0, 0.0, 5.0]], (500_000, 1))
    ticks = []
    done = threading.Event()

    def count():
        while not done.is_set():
            ticks.append(1)

    t = threading.Thread(target=count)
    t.start()
    a.allocate(d)
    done.set()
    t.join()
    assert len(ticks) > 1000, f"only {len(ticks)} ticks of the other thread during the batch"


def test_simulate_returns_the_run_as_arrays():
    r = quadstep.simulate(2.0, seed=3, ideal=True)
    n = len(r["t"])
    assert r["outcome"] == "completed"
    assert n > 1000 and r["r"].shape == (n, 3) and r["q"].shape == (n, 4) and r["rotor"].shape == (n, 4)
    np.testing.assert_allclose(np.linalg.norm(r["q"], axis=1), 1.0, atol=1e-9)
    assert (r["rotor"] <= WMAX + 1e-9).all()
    # Same seed, same run.
    again = quadstep.simulate(2.0, seed=3, ideal=True)
    np.testing.assert_array_equal(r["phi_deg"], again["phi_deg"])
    with pytest.raises(ValueError, match="law"):
        quadstep.simulate(2.0, law="pid")


def test_the_peer_laws_fly_and_read_their_own_gains():
    for law in ("se3", "px4", "indi"):
        r = quadstep.simulate(1.0, seed=1, ideal=True, law=law)
        assert r["outcome"] == "completed", law
    # k5, k6 are a peer law's own two gains (se3: k_r, k_w).
    a = quadstep.simulate(1.0, seed=1, ideal=True, law="se3")
    b = quadstep.simulate(1.0, seed=1, ideal=True, law="se3", k5=300.0, k6=30.0)
    assert not np.array_equal(a["phi_deg"], b["phi_deg"])
    with pytest.raises(ValueError, match="attitude_control.se3.k_w"):
        quadstep.simulate(1.0, law="se3", k6=-1.0)


def test_monte_carlo_columns_are_ready_for_a_data_frame():
    res = quadstep.monte_carlo(runs=2, law="corrected")
    cols = res["runs"]
    lengths = {len(v) for v in cols.values()}
    assert lengths == {2 * len(res["speeds"])}
    assert res["law"] == "corrected" and res["steps"] > 0
    assert set(cols["outcome"]) <= {"completed"} or all(isinstance(o, str) for o in cols["outcome"])
    assert (cols["peak_phi_deg"] >= 0).all()
    with pytest.raises(ValueError, match="runs"):
        quadstep.monte_carlo(runs=0)


def test_inputs_numpy_would_coerce_silently_are_refused():
    a = paper()
    with pytest.raises(ValueError, match=r"shape \[2, 3, 4\]"):
        a.allocate(np.zeros((2, 3, 4)))
    with pytest.raises(ValueError, match="complex"):
        a.allocate(np.array([[HOVER, 0, 0, 0]], dtype=complex))
    with pytest.raises(ValueError, match="masked"):
        a.allocate(np.ma.masked_array([[HOVER, 0, 0, 0]], mask=[[False, True, False, False]]))
    with pytest.raises(ValueError, match="arm_length"):
        quadstep.Allocator.plus(-0.277, 1.57e-5, 7.6e-6, WMAX)
    with pytest.raises(ValueError, match="not finite"):
        a.native_ns_per_demand(np.full((3, 4), np.nan))
    assert a.native_ns_per_demand(np.array([[HOVER, 0, 0, 0]])) > 0


def test_a_batch_too_large_for_memory_raises_memory_error():
    # 2^44 rows that take no memory as a strided view; their copy cannot be made.
    huge = np.lib.stride_tricks.as_strided(np.zeros(4), shape=(2**44, 4), strides=(0, 8))
    with pytest.raises(MemoryError, match="smaller batches"):
        paper().allocate(huge)


def test_a_complete_scenario_is_not_taken_as_a_configuration(tmp_path):
    text = quadstep_paper_toml() + (
        "\n[flight]\nspeed = 1.0\nseed = 3\ninitial_attitude = [0.0, 0.0, 0.0, 1.0]\ninitial_body_rate = [0.0, 0.0, 0.0]\n"
    )
    p = tmp_path / "cex.toml"
    p.write_text(text)
    with pytest.raises(ValueError, match=r"\[flight\]"):
        quadstep.simulate(1.0, config=str(p))
    with pytest.raises(ValueError, match=r"\[flight\]"):
        quadstep.Allocator.from_scenario(str(p))


def quadstep_paper_toml():
    import pathlib

    return (pathlib.Path(__file__).resolve().parents[3] / "configs" / "paper.toml").read_text()

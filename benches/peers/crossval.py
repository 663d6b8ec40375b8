"""quadstep's plant and se3 law against RotorPy's, sample by sample.

    python3 -m venv /tmp/peers && /tmp/peers/bin/pip install -r benches/peers/requirements.txt
    /tmp/peers/bin/pip install ./bindings/python
    /tmp/peers/bin/python benches/peers/crossval.py [--out reports/rotorpy.md]

RotorPy 3.0.0 is set up with the paper's vehicle (configs/paper.toml): mass,
inertia tensor, arm and '+' layout, k_f, k_tau, rotor speed limits, tau_m;
aerodynamics off, no ground, no noise. quadstep flies `ideal` runs: no
sensor noise, no disturbances, no model error. Three comparisons:

1. **The plant, one step at a time.** From each sample of a quadstep run
   (position, velocity, attitude, rate, rotor speeds), RotorPy's Multirotor
   integrates one 1 ms step under quadstep's rotor command of that sample,
   with a tight integrator (DOP853, rtol = atol = 1e-12), and the result is
   compared with quadstep's next sample. This isolates the rigid body, the
   rotor lag and the mixer: no controller is involved.
2. **The closed loop, a 0.2 m step** (hover at P1, the reference moved 0.2 m
   along x at once): quadstep's se3 law under the paper's position loop,
   against RotorPy's SE3Control with the same attitude gains and the paper's
   position gains (kp_pos = [k3, k3, k1], kd_pos = [k4, k4, k2]) and the same
   reference, given without velocity or acceleration, as the paper's loop
   has none. Both start from the same hover state.
3. **The closed loop, the paper's waypoints at 1 m/s**, the same way.

RotorPy runs with its default integrator (RK45, scipy's default tolerances)
for 2 and 3, as its users fly it, and with the tight one; each difference is
reported for both.
"""
import argparse
import math
import subprocess
import sys
import tempfile
import tomllib
from pathlib import Path

# This folder holds rotorpy.py: keep it off the import path so `import rotorpy` finds the package.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402

import quadstep  # noqa: E402
import rotorpy  # noqa: E402
from rotorpy.controllers.quadrotor_control import SE3Control  # noqa: E402
from rotorpy.vehicles.multirotor import Multirotor  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
TIGHT = {"method": "DOP853", "rtol": 1e-12, "atol": 1e-12}
DEFAULT = {"method": "RK45"}


def paper_toml(binary):
    return subprocess.run([binary, "config"], check=True, capture_output=True, text=True).stdout


def rotorpy_params(cfg, kp_att, kd_att):
    """RotorPy's parameter dict for the scenario's vehicle."""
    v, inertia, rot = cfg["vehicle"], cfg["vehicle"]["inertia"], cfg["rotors"]
    # configs/paper.toml's products are "integral" (J_xy = integral of x y dm):
    # the tensor's off-diagonal entries are their negatives, as quadstep builds it.
    sign = -1.0 if inertia.get("products", "integral") == "integral" else 1.0
    if v["layout"] != "plus":
        raise SystemExit(f"crossval.py maps the 'plus' layout only, not {v['layout']!r}")
    arm = v["arm_length"]
    rpm = math.pi / 30.0
    return {
        "mass": v["mass"],
        "Ixx": inertia["xx"], "Iyy": inertia["yy"], "Izz": inertia["zz"],
        "Ixy": sign * inertia["xy"], "Ixz": sign * inertia["xz"], "Iyz": sign * inertia["yz"],
        "c_Dx": 0.0, "c_Dy": 0.0, "c_Dz": 0.0,
        "num_rotors": 4,
        # quadstep's '+' layout: rotor 1 on +x_b, then clockwise seen from above
        # (azimuths 0, -90, 180, 90 deg); 1 and 3 clockwise (reaction +k_tau w^2 about z_b).
        "rotor_pos": {
            "r1": np.array([arm, 0.0, 0.0]),
            "r2": np.array([0.0, -arm, 0.0]),
            "r3": np.array([-arm, 0.0, 0.0]),
            "r4": np.array([0.0, arm, 0.0]),
        },
        "rotor_directions": np.array([1, -1, 1, -1]),
        "rI": np.zeros(3),
        "k_eta": v["k_f"], "k_m": v["k_tau"],
        "k_d": 0.0, "k_z": 0.0, "k_h": 0.0, "k_flap": 0.0,
        "tau_m": rot["tau_m"],
        "rotor_speed_min": rot["min_speed_rpm"] * rpm,
        "rotor_speed_max": rot["max_speed_rpm"] * rpm,
        "motor_noise_std": 0.0,
        "kp_att": kp_att, "kd_att": kd_att,
    }, cfg["vehicle"]["gravity"]


def state_of(run, k):
    return {
        "x": run["r"][k].copy(), "v": run["v"][k].copy(), "q": run["q"][k].copy(), "w": run["w"][k].copy(),
        "wind": np.zeros(3), "rotor_speeds": run["rotor"][k][:4].copy(),
    }


def qmul(a, b):
    """Hamilton product of scalar-last quaternions (quadstep's quat::product, scipy's order)."""
    av, aw, bv, bw = a[:3], a[3], b[:3], b[3]
    return np.concatenate([aw * bv + bw * av + np.cross(av, bv), [aw * bw - np.dot(av, bv)]])


def angle(q1, q2):
    """The rotation angle between two attitudes (deg), accurate near zero (atan2, not acos)."""
    e = qmul(np.concatenate([-q1[:3], [q1[3]]]), q2)
    return math.degrees(2.0 * math.atan2(float(np.linalg.norm(e[:3])), abs(float(e[3]))))


def paper_position_loop(cfg, params, g, r, v, r_d):
    """The paper's position loop (eqs. 19-25) as quadstep's src/control/position.rs
    evaluates it: P-D on position without a velocity reference, the tilt and thrust
    limits, `q_d = q_a (x) q_psi`. Returns the thrust (N) and q_d (scalar last)."""
    pc, m = cfg["position_control"], params["mass"]
    s_max, c_max = math.sin(math.radians(pc["phi_max_deg"])), math.cos(math.radians(pc["phi_max_deg"]))
    a_z = g - pc["k1"] * (r[2] - r_d[2]) - pc["k2"] * v[2]
    hx = -pc["k3"] * (r[0] - r_d[0]) - pc["k4"] * v[0]
    hy = -pc["k3"] * (r[1] - r_d[1]) - pc["k4"] * v[1]
    h = math.hypot(hx, hy)
    if a_z > 0.0:
        total = math.hypot(h, a_z)
        f_free = m * a_z / c_max if h > s_max * total else m * total
    else:
        f_free = -math.inf
    f = min(max(f_free, pc["f_min"]), pc["f_max"])
    limited = f != f_free or (a_z > 0.0 and h > s_max * math.hypot(h, a_z))
    nx, ny = m * hx / f, m * hy / f
    n_xy = math.hypot(nx, ny)
    if n_xy > s_max:
        limited = True
        nx, ny = nx * s_max / n_xy, ny * s_max / n_xy
    nz = math.sqrt(max(0.0, 1.0 - nx * nx - ny * ny))
    c = math.sqrt(max(0.0, 0.5 * (1.0 + nz)))
    inv = 0.5 / max(c, 1e-12)
    q_a = np.array([-ny * inv, nx * inv, 0.0, c])
    psi = math.radians(pc["psi_deg"])
    return f, qmul(q_a, np.array([0.0, 0.0, math.sin(0.5 * psi), math.cos(0.5 * psi)])), limited


class PaperLoopSE3(SE3Control):
    """RotorPy's SE3 attitude law and allocation (SE3Control.update's lines
    from the orientation error on), under the paper's position loop in place
    of RotorPy's: what is left between it and quadstep is the allocation and
    the integrator."""

    def __init__(self, params, cfg, g):
        super().__init__(params)
        self.cfg, self.params, self.g = cfg, params, g

    def update(self, t, state, flat_output):
        f, q_d, _ = paper_position_loop(self.cfg, self.params, self.g, state["x"], state["v"], flat_output["x"])
        R = Rotation.from_quat(state["q"]).as_matrix()
        R_des = Rotation.from_quat(q_d).as_matrix()
        S_err = 0.5 * (R_des.T @ R - R.T @ R_des)
        att_err = np.array([-S_err[1, 2], S_err[0, 2], -S_err[0, 1]])
        w = state["w"]
        u2 = self.inertia @ (-self.kp_att * att_err - self.kd_att * w) + np.cross(w, self.inertia @ w)
        thrusts = self.TM_to_f @ np.array([f, u2[0], u2[1], u2[2]])
        speeds = thrusts / self.k_eta
        return {"cmd_motor_speeds": np.sign(speeds) * np.sqrt(np.abs(speeds))}


def fly_quadstep(text, speed):
    with tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False) as f:
        f.write(text)
        path = f.name
    run = quadstep.simulate(speed, seed=0, config=path, ideal=True, law="se3")
    Path(path).unlink()
    if run["outcome"] != "completed":
        raise SystemExit(f"quadstep's run did not complete: {run['outcome']}")
    return run


def one_step_defects(run, params, g, every):
    """Largest one-step differences RotorPy - quadstep over the samples (1.)."""
    quad = Multirotor(params, initial_state=state_of(run, 0), control_abstraction="cmd_motor_speeds",
                      aero=False, enable_ground=False, integrator_kwargs=TIGHT)
    quad.g, quad.weight = g, np.array([0.0, 0.0, -params["mass"] * g])
    dt = float(run["t"][1] - run["t"][0])
    worst = {"r": 0.0, "v": 0.0, "q": 0.0, "w": 0.0, "rotor": 0.0}
    n = 0
    for k in range(0, len(run["t"]) - 1, every):
        s = quad.step(state_of(run, k), {"cmd_motor_speeds": run["rotor_cmd"][k][:4]}, dt)
        worst["r"] = max(worst["r"], float(np.linalg.norm(s["x"] - run["r"][k + 1])))
        worst["v"] = max(worst["v"], float(np.linalg.norm(s["v"] - run["v"][k + 1])))
        worst["q"] = max(worst["q"], angle(s["q"], run["q"][k + 1]))
        worst["w"] = max(worst["w"], float(np.abs(s["w"] - run["w"][k + 1]).max()))
        worst["rotor"] = max(worst["rotor"], float(np.abs(s["rotor_speeds"] - run["rotor"][k + 1][:4]).max()))
        n += 1
    return worst, n


def fly_rotorpy(run, params, g, cfg, integrator, paper_loop=False):
    """RotorPy's SE3Control (or, with `paper_loop`, its attitude part under the
    paper's position loop) on quadstep's reference from quadstep's first state (2., 3.)."""
    quad = Multirotor(params, initial_state=state_of(run, 0), control_abstraction="cmd_motor_speeds",
                      aero=False, enable_ground=False, integrator_kwargs=integrator)
    quad.g, quad.weight = g, np.array([0.0, 0.0, -params["mass"] * g])
    ctrl = PaperLoopSE3(params, cfg, g) if paper_loop else SE3Control(params)
    ctrl.g = g
    pc = cfg["position_control"]
    ctrl.kp_pos = np.array([pc["k3"], pc["k3"], pc["k1"]])
    ctrl.kd_pos = np.array([pc["k4"], pc["k4"], pc["k2"]])
    yaw = math.radians(pc["psi_deg"])
    dt = float(run["t"][1] - run["t"][0])
    s = state_of(run, 0)
    out = {"r": [], "q": [], "rotor": []}
    zero = np.zeros(3)
    for k in range(len(run["t"])):
        out["r"].append(s["x"].copy())
        out["q"].append(s["q"].copy())
        out["rotor"].append(s["rotor_speeds"].copy())
        flat = {"x": run["r_d"][k], "x_dot": zero, "x_ddot": zero, "x_dddot": zero, "x_ddddot": zero,
                "yaw": yaw, "yaw_dot": 0.0}
        s = quad.step(s, ctrl.update(run["t"][k], s, flat), dt)
    return {k: np.array(v) for k, v in out.items()}


def differences(run, other):
    dr = np.linalg.norm(other["r"] - run["r"], axis=1)
    dq = np.array([angle(a, b) for a, b in zip(other["q"], run["q"])])
    dw = np.abs(other["rotor"] - run["rotor"][:, :4]).max(axis=1)
    k = [int(np.argmax(d)) for d in (dr, dq, dw)]
    t = run["t"]
    return (dr[k[0]], t[k[0]]), (dq[k[1]], t[k[1]]), (dw[k[2]], t[k[2]])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--binary", default=str(ROOT / "target" / "release" / "quadstep"))
    ap.add_argument("--out", help="write the markdown table here (default: print it)")
    ap.add_argument("--every", type=int, default=1, help="test every n-th sample in the one-step comparison")
    a = ap.parse_args()
    if a.out and Path(a.out).resolve() in (Path(a.binary).resolve(), Path(__file__).resolve()):
        raise SystemExit(f"--out {a.out} is an input of this script (the quadstep binary or the script): choose another file")
    if a.every < 1:
        raise SystemExit(f"--every {a.every}: give a whole number of samples >= 1")
    text = paper_toml(a.binary).replace('law = "paper"', 'law = "se3"', 1)
    cfg = tomllib.loads(text)
    # The se3 law's hand gains, which the paper scenario flies (quadstep config shows them).
    kp_att, kd_att = 310.0, 57.0
    params, g = rotorpy_params(cfg, kp_att, kd_att)
    step = text.replace(
        "waypoints = [[0.0, 0.0, 0.0], [0.0, 0.0, 8.0], [8.0, 0.0, 8.0], [8.0, 8.0, 8.0], [8.0, 8.0, 0.0]]",
        "waypoints = [[0.0, 0.0, 0.0], [0.2, 0.0, 0.0]]", 1)
    if step == text:
        raise SystemExit("the paper scenario's waypoints line changed: update crossval.py")
    lines = [
        "# quadstep against RotorPy, sample by sample",
        "",
        f"Generated by `benches/peers/crossval.py` (RotorPy {rotorpy.__version__ if hasattr(rotorpy, '__version__') else '3.0.0'}, "
        f"Python {sys.version.split()[0]}); the paper's vehicle in both, aerodynamics off, quadstep's `ideal` runs.",
        "",
    ]
    # 0.2 m at 50 m/s (the fastest reference allowed): the reference jumps in 4 ms.
    runs = {"step": fly_quadstep(step, 50.0), "mission": fly_quadstep(text, 1.0)}
    lines += ["## 1. The plant: one 1 ms step from each quadstep sample under its rotor command", "",
              "| run | samples | position (m) | velocity (m/s) | attitude (deg) | rate (rad/s) | rotor speed (rad/s) |",
              "|---|---|---|---|---|---|---|"]
    plant = {}
    for name, run in runs.items():
        w, n = one_step_defects(run, params, g, a.every if name == "mission" else 1)
        plant[name] = w
        lines.append(f"| {name} | {n} | {w['r']:.2e} | {w['v']:.2e} | {w['q']:.2e} | {w['w']:.2e} | {w['rotor']:.2e} |")
    lines += ["", "## 2-3. The closed loop: RotorPy against quadstep's se3 law, largest differences (at time)",
              "", "RotorPy's controller: `SE3Control` (its own position loop, with the paper's gains), or its SE3 "
              "attitude law and allocation under the paper's position loop.", "",
              "| run | RotorPy controller | RotorPy integrator | position (m) | attitude (deg) | rotor speed (rad/s) | quadstep steps saturated |",
              "|---|---|---|---|---|---|---|"]
    found = {}
    for name, run in runs.items():
        sat = int(np.count_nonzero(run["saturated"]))
        for loop, loop_label in ((False, "SE3Control"), (True, "SE3 attitude, paper position loop")):
            for label, integ in (("RK45, scipy defaults", DEFAULT), ("DOP853, 1e-12", TIGHT)):
                d = differences(run, fly_rotorpy(run, params, g, cfg, integ, loop))
                found[(name, loop, label)] = d
                (dr, tr), (dq, tq), (dw, tw) = d
                lines.append(f"| {name} | {loop_label} | {label} | {dr:.2e} (t = {tr:.3f} s) | {dq:.2e} (t = {tq:.3f} s) "
                             f"| {dw:.2e} (t = {tw:.3f} s) | {sat} of {len(run['t'])} |")
    tight = "DOP853, 1e-12"
    m_own, m_paper = found[("mission", False, tight)], found[("mission", True, tight)]
    s_paper = found[("step", True, tight)]
    sat_step = int(np.count_nonzero(runs["step"]["saturated"]))
    first_sat = float(runs["step"]["t"][np.argmax(runs["step"]["saturated"])]) if sat_step else float("nan")
    integ_gap = max(abs(found[(n, lp, "RK45, scipy defaults")][0][0] - found[(n, lp, tight)][0][0])
                    for n in runs for lp in (False, True))
    mission = runs["mission"]
    limited = sum(paper_position_loop(cfg, params, g, mission["r"][k], mission["v"][k], mission["r_d"][k])[2]
                  for k in range(len(mission["t"])))
    wp = np.array(cfg["mission"]["waypoints"])
    # When quadstep's own reference reaches each waypoint past P1.
    corners = np.array([mission["t"][int(np.argmin(np.linalg.norm(mission["r_d"] - p, axis=1)))] for p in wp[1:]])
    t_max = m_own[1][1]
    near = int(np.argmin(np.abs(corners - t_max)))
    corner_text = f"{t_max - corners[near]:+.2f} s from the reference's arrival at P{near + 2} (t = {corners[near]:.0f} s)"
    limits_text = (f"which the paper's loop meets in {limited} of the mission's {len(mission['t'])} samples"
                   if limited else "though the paper's loop meets neither limit on this mission")
    lines += ["", "## What the differences are", "",
              f"- **The plant** (rigid body, rotor lag, '+' mixer) agrees to the integrators' error: one step from "
              f"any sample lands within {max(w['r'] for w in plant.values()):.1e} m and "
              f"{max(w['q'] for w in plant.values()):.1e} deg of quadstep's next sample (table 1). quadstep integrates the rotor lag exactly and the rigid body by "
              "one RK4 step per 1 ms; RotorPy integrates both with scipy.",
              f"- **The se3 law and the allocation**, flown under one position loop on both sides, agree on the "
              f"mission to {m_paper[0][0]:.1e} m, {m_paper[1][0]:.1e} deg and {m_paper[2][0]:.1e} rad/s of rotor speed "
              "over the whole flight: quadstep's QP meets every demand there, as RotorPy's exact inverse of the mixer "
              "does, so the two allocations coincide.",
              f"- **RotorPy's own position loop** (`SE3Control`) is what separates the full controllers: "
              f"{m_own[0][0]:.2e} m and {m_own[1][0]:.2f} deg on the mission (the attitude's largest at t = {t_max:.2f} s, "
              f"{corner_text}). It thrusts the force's projection on the body z axis (`u1 = F_des . b3`) where the paper "
              "thrusts its norm; it builds R_des from b3 and the heading vector (b2 = b3 x c1) where the paper tilts "
              f"about k x n; and it has no tilt or thrust limits, {limits_text}.",
              f"- **Saturation**: the 0.2 m step saturates the rotors in {sat_step} of quadstep's steps (first at "
              f"t = {first_sat:.3f} s). There quadstep's QP gives way by its weights while RotorPy clips each rotor's "
              f"speed after the exact inverse; with one position loop that alone leaves {s_paper[0][0]:.1e} m, "
              f"{s_paper[1][0]:.2f} deg and {s_paper[2][0]:.1f} rad/s of rotor speed between them.",
              f"- **RotorPy's integrator** changes none of this: scipy's default RK45 and DOP853 at 1e-12 differ "
              f"by at most {integ_gap:.1e} m in the largest position differences.",
              ""]
    table = "\n".join(lines) + "\n"
    if a.out:
        Path(a.out).parent.mkdir(parents=True, exist_ok=True)
        Path(a.out).write_text(table)
    print(table)


if __name__ == "__main__":
    main()

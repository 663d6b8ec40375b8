"""quadstep against RotorPy on the same mission, in one run.

    python3 -m venv /tmp/peers && /tmp/peers/bin/pip install -r benches/peers/requirements.txt
    cargo build --release
    /tmp/peers/bin/python benches/peers/rotorpy.py [speed_m_s] [quadstep_binary]

The mission is the paper's (configs/paper.toml): waypoints P1..P5 flown at a
constant speed along the polyline, then 5 s holding P5. RotorPy 3.0.0 flies
its default multirotor (Crazyflie parameters, SE3 controller, rotor dynamics,
aerodynamic drag, scipy RK45 per step) at 100 Hz and at 1 kHz; quadstep flies
its paper scenario at 1 kHz (noisy sensors, Gauss-Markov disturbances, model
error, position loop, attitude law, exact allocation, RK4 with rotor lag), as
`quadstep simulate` reports it. Each side is timed by its own clock, steps
per second of wall time on one core; the ratio is quadstep's over RotorPy's.
Not equal vehicles: RotorPy's is a 30 g Crazyflie, quadstep's the paper's 1.2 kg
quadrotor; each flies its own controller on the same path.
"""
import platform
import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path

# This file is called rotorpy.py: keep its own folder off the import path so
# `import rotorpy` finds the package, not this script.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]

import numpy as np  # noqa: E402

import rotorpy  # noqa: E402
from rotorpy.controllers.quadrotor_control import SE3Control  # noqa: E402
from rotorpy.environments import Environment  # noqa: E402
from rotorpy.vehicles.crazyflie_params import quad_params  # noqa: E402
from rotorpy.vehicles.multirotor import Multirotor  # noqa: E402
from rotorpy.world import World  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]
speed = float(sys.argv[1]) if len(sys.argv) > 1 else 1.0
binary = sys.argv[2] if len(sys.argv) > 2 else str(ROOT / "target" / "release" / "quadstep")
paper = tomllib.loads((ROOT / "configs" / "paper.toml").read_text())
points = np.array(paper["mission"]["waypoints"], dtype=float)
settle = 5.0


class Polyline:
    """The constant-speed polyline reference, as RotorPy's flat outputs."""

    def __init__(self, points, speed):
        self.points, self.speed = points, speed
        seg = np.linalg.norm(np.diff(points, axis=0), axis=1)
        self.cum = np.concatenate([[0.0], np.cumsum(seg)])

    def duration(self):
        return self.cum[-1] / self.speed

    def update(self, t):
        s = min(max(self.speed * t, 0.0), self.cum[-1])
        k = min(max(int(np.searchsorted(self.cum, s, side="right")) - 1, 0), len(self.points) - 2)
        d = self.points[k + 1] - self.points[k]
        length = self.cum[k + 1] - self.cum[k]
        x = self.points[k] + d * (s - self.cum[k]) / length
        moving = self.speed * t < self.cum[-1]
        v = d / length * self.speed if moving else np.zeros(3)
        z = np.zeros(3)
        return {"x": x, "x_dot": v, "x_ddot": z, "x_dddot": z, "x_ddddot": z, "yaw": 0.0, "yaw_dot": 0.0, "yaw_ddot": 0.0}


def rotorpy_steps_per_second(rate):
    ref = Polyline(points, speed)
    t_final = ref.duration() + settle
    x0 = {
        "x": points[0].copy(),
        "v": np.zeros(3),
        "q": np.array([0, 0, 0, 1.0]),
        "w": np.zeros(3),
        "wind": np.zeros(3),
        "rotor_speeds": np.full(4, 1788.53),
    }
    env = Environment(
        vehicle=Multirotor(quad_params, initial_state=x0),
        controller=SE3Control(quad_params),
        trajectory=ref,
        world=World.empty((-20, 20, -20, 20, -20, 20)),
        sim_rate=rate,
    )
    start = time.perf_counter()
    result = env.run(t_final=t_final, use_mocap=False, terminate=False, plot=False, animate_bool=False, verbose=False)
    wall = time.perf_counter() - start
    steps = len(result["time"])
    end = result["state"]["x"][-1]
    return steps / wall, steps, wall, float(np.linalg.norm(end - points[-1]))


def quadstep_steps_per_second():
    out = subprocess.run(
        [binary, "simulate", "--speed", str(speed), "--seed", "1"], capture_output=True, text=True, check=True
    ).stdout
    m = re.search(r"wall time\s+([0-9.]+) s \(([0-9.]+) simulated s, ([0-9.]+) ns per control step\)", out)
    if not m:
        sys.exit(f"could not read quadstep's timing line from:\n{out}")
    ns = float(m.group(3))
    final = float(re.search(r"final distance to P5\s+([0-9.]+) m", out).group(1))
    return 1e9 / ns, float(m.group(2)) * 1000.0, ns, final


print(f"machine: {platform.machine()}, {platform.processor() or 'cpu'}; Python {platform.python_version()}; RotorPy {rotorpy.__version__ if hasattr(rotorpy, '__version__') else '3.0.0'}, numpy {np.__version__}")
print(f"mission: configs/paper.toml waypoints at {speed} m/s, then {settle} s hold")
q_rate, q_steps, q_ns, q_final = quadstep_steps_per_second()
print(f"quadstep      1000 Hz: {q_rate:12,.0f} steps/s ({q_steps:,.0f} steps, {q_ns:.0f} ns per step, {q_final:.3f} m from P5 at the end)")
for rate in (100, 1000):
    r_rate, r_steps, r_wall, r_final = rotorpy_steps_per_second(rate)
    print(
        f"RotorPy {rate:5d} Hz: {r_rate:12,.0f} steps/s ({r_steps:,} steps in {r_wall:.1f} s, {r_final:.3f} m from P5 at the end)"
        f" -> ratio {q_rate / r_rate:,.0f}"
    )

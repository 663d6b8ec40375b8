"""RotorPy's MinSnap on the paper's waypoints, sampled, as the fixture that
tests/minsnap_rotorpy.rs compares quadstep's port (src/sim/minsnap.rs) with.

    /tmp/peers/bin/python benches/peers/minsnap.py --out tests/data/minsnap_rotorpy.csv

(the venv of benches/peers/crossval.py). RotorPy 3.0.0's MinSnap with its
defaults (v_max = 3 m/s, rest at both ends, yaw 0) at each mission speed as
v_avg; one row per speed and sample time: position, velocity, acceleration,
jerk and snap (inertial, m and s).
"""
import argparse
import csv
import sys

from pathlib import Path

import numpy as np

# benches/peers/rotorpy.py would shadow the package: import it from the venv.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
from rotorpy.trajectories.minsnap import MinSnap  # noqa: E402

WAYPOINTS = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 8.0], [8.0, 0.0, 8.0], [8.0, 8.0, 8.0], [8.0, 8.0, 0.0]])
SPEEDS = [0.5, 1.0, 2.0]
STEP = 0.25  # s


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True)
    a = ap.parse_args()
    if a.out.endswith(".py"):
        sys.exit(f"--out {a.out}: refusing to write over a script")
    rows = []
    for v in SPEEDS:
        traj = MinSnap(WAYPOINTS, v_avg=v, verbose=False)
        end = float(traj.t_keyframes[-1])
        n = int(round(end / STEP))
        for k in range(n + 1):
            t = k * STEP
            f = traj.update(t)
            row = [v, t]
            for key in ["x", "x_dot", "x_ddot", "x_dddot", "x_ddddot"]:
                row.extend(float(x) for x in f[key])
            rows.append(row)
    with open(a.out, "w", newline="") as fh:
        w = csv.writer(fh)
        head = ["speed", "t"]
        for name in ["x", "v", "a", "j", "s"]:
            head.extend(f"{name}_{c}" for c in "xyz")
        w.writerow(head)
        for r in rows:
            w.writerow([repr(x) for x in r])


if __name__ == "__main__":
    main()

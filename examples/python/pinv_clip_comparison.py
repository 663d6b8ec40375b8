"""quadstep's allocation beside the pseudo-inverse-and-clip most Python
simulators use, on demands that saturate the paper's quadrotor.

    pip install ./bindings/python
    python examples/python/pinv_clip_comparison.py

Pseudo-inverse-and-clip: u = M^+ d (u = Omega^2), each u_i clipped to
[Omega_min^2, Omega_max^2]. When d is beyond reach, clipping changes the
wrench in ways nobody chose: it can lose roll and pitch (what keeps the
vehicle upright) to keep thrust or yaw. quadstep solves the box-constrained
weighted least-squares problem exactly, with roll and pitch first.
"""
import math

import numpy as np

import quadstep

L, K_F, K_TAU = 0.277, 1.57e-5, 7.6e-6
WMAX = 7000.0 * math.pi / 30.0
HOVER = 11.772

# The + layout's mixing matrix (rotor 1 on x_b, 1 and 3 clockwise): wrench = M u.
x = np.array([L, 0.0, -L, 0.0])
y = np.array([0.0, -L, 0.0, L])
s = np.array([1.0, -1.0, 1.0, -1.0])
M = np.vstack([K_F * np.ones(4), K_F * y, -K_F * x, K_TAU * s])


def pinv_clip(d):
    u = np.clip(d @ np.linalg.pinv(M).T, 0.0, WMAX**2)
    return u @ M.T


# Hover plus a roll demand growing past what the rotors give, with some yaw.
roll = np.linspace(0.0, 4.0, 9)
demands = np.column_stack([np.full(9, HOVER), roll, np.zeros(9), np.full(9, 0.3)])
alloc = quadstep.Allocator.plus(L, K_F, K_TAU, WMAX)
q = alloc.allocate(demands)
c = pinv_clip(demands)

print("demanded roll | quadstep roll, thrust, yaw | pinv+clip roll, thrust, yaw | quadstep gave way")
for i, d in enumerate(demands):
    names = [n for n, g in zip(["thrust", "roll", "pitch", "yaw"], q["gave_way"][i]) if g] or ["-"]
    print(
        f"{d[1]:8.2f} N m  | {q['wrench'][i, 1]:6.3f} {q['wrench'][i, 0]:7.3f} {q['wrench'][i, 3]:6.3f}"
        f"       | {c[i, 1]:6.3f} {c[i, 0]:7.3f} {c[i, 3]:6.3f}       | {','.join(names)}"
    )
# Weighted squared wrench error (the priorities [thrust, roll, pitch, yaw] = [10, 100, 100, 1]).
w = np.array([10.0, 100.0, 100.0, 1.0])
jq = ((q["wrench"] - demands) ** 2 * w).sum(axis=1)
jc = ((c - demands) ** 2 * w).sum(axis=1)
print(f"weighted error, summed over the sweep: quadstep {jq.sum():.3f}, pinv+clip {jc.sum():.3f}")
assert (jq <= jc + 1e-9).all(), "the exact QP is never worse than clipping on its own objective"

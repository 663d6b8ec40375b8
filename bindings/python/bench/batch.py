"""The Python batch call against the Rust solver alone, side by side in one
process: N demands (half near hover, half saturating, as benches/allocation.rs
draws them), the paper's quadrotor. Target (issue 15): the batch costs at most
2x the Rust per-demand time at N = 100,000.

    python bindings/python/bench/batch.py [N] [repeats]
"""
import math
import platform
import sys
import time

import numpy as np

import quadstep

n = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 9
rng = np.random.default_rng(1)
inside = np.column_stack([rng.uniform(8, 16, n // 2), rng.uniform(-0.5, 0.5, (n // 2, 3))])
outside = np.column_stack(
    [rng.uniform(0, 45, n - n // 2), rng.uniform(-4, 4, (n - n // 2, 2)), rng.uniform(-10, 10, n - n // 2)]
)
demands = np.empty((n, 4))
demands[0::2], demands[1::2] = inside, outside

alloc = quadstep.Allocator.plus(0.277, 1.57e-5, 7.6e-6, 7000.0 * math.pi / 30.0)
alloc.allocate(demands)  # warm-up
py_ns, rust_ns = [], []
for _ in range(repeats):  # interleaved, so drift hits both alike
    t = time.perf_counter()
    alloc.allocate(demands)
    py_ns.append((time.perf_counter() - t) * 1e9 / n)
    rust_ns.append(alloc.native_ns_per_demand(demands, 1))
py, rust = float(np.median(py_ns)), float(np.median(rust_ns))
print(f"quadstep {quadstep.__version__}, numpy {np.__version__}, Python {platform.python_version()}, N = {n}")
print(f"Python batch : {py:7.1f} ns per demand (median of {repeats})")
print(f"Rust alone   : {rust:7.1f} ns per demand (median of {repeats})")
print(f"ratio        : {py / rust:.2f}x (target <= 2)")

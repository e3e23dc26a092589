#!/usr/bin/env python3
"""CpgVecEnv's scaling from Python, under random and under zero actions (BENCHMARKS.md, the
Python environment): steps/s of CpgVecEnv(n) and of its core (`_core.VecEnv`, no info dict)
for n = 1, 2, three interleaved repetitions of 3,000 steps after 50 of warm-up.

    python3 scripts/vec_scaling.py
"""

import os
import time

# NumPy's BLAS threads busy-wait and would take a core from the copies on a 2-core machine.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import quadcpg  # noqa: E402

STEPS = 3000
rng = np.random.default_rng(0)
A = rng.uniform(-1, 1, (STEPS + 50, 2, 8))
for rep in range(3):
    for n in (1, 2):
        v = quadcpg.CpgVecEnv(n, gait="trot")
        v.reset(seed=0)
        core = v._env
        for k in range(50):
            v.step(A[k, :n])
        t = time.perf_counter()
        for k in range(STEPS):
            v.step(A[50 + k, :n])
        wrap = STEPS * n / (time.perf_counter() - t)
        t = time.perf_counter()
        for k in range(STEPS):
            core.step(A[50 + k, :n])
        c = STEPS * n / (time.perf_counter() - t)
        z = np.zeros((n, 8))
        t = time.perf_counter()
        for k in range(STEPS):
            core.step(z)
        cz = STEPS * n / (time.perf_counter() - t)
        print(f"repeat {rep + 1}, n={n}: CpgVecEnv (random actions) {wrap:.0f}, core (random) {c:.0f}, core (zero actions) {cz:.0f} steps/s")
        v.close()

"""The beam's full design (n = 40: Corollary 1 dual + Corollary 2, paper Tables I/II) called
from Python, timed like `cargo bench -p phs-lmi --bench design` times it from Rust: the same
plant (the bench's `beam(10)`, rebuilt here in NumPy), the same parameters, wall time of
`observer_lmi` + `feedback_lmi` (conversions, design, certificate), medians of several runs.

Run: python crates/phs-py/bench/design.py [RUNS]   (prints one JSON line)
"""

import json
import statistics
import sys
import time

import numpy as np

import phs_obsf


def beam(nd):
    """The bench's beam design model (crates/phs-lmi/tests/common/mod.rs)."""
    h = 2.0 / (2.0 * nd + 1.0)
    n = 4 * nd
    Dm = (np.eye(nd) - np.eye(nd, k=-1)) / h**2
    Fm = (np.eye(nd) + np.eye(nd, k=-1)) / (2.0 * h)
    J = np.zeros((n, n))
    s = [slice(k * nd, (k + 1) * nd) for k in range(4)]
    J[s[0], s[1]] = Dm
    J[s[1], s[0]] = -Dm.T
    J[s[0], s[3]] = -Fm
    J[s[3], s[0]] = Fm.T
    J[s[2], s[3]] = Dm
    J[s[3], s[2]] = -Dm.T
    B = np.zeros((n, 2))
    B[2 * nd - 1, 0] = 1.0 / h
    B[4 * nd - 1, 0] = 0.5
    B[4 * nd - 1, 1] = 1.0 / h
    return phs_obsf.LinearPhs(J, np.zeros((n, n)), h * np.eye(n), B)


def pair(plant, solver):
    t0 = time.perf_counter()
    obs = phs_obsf.observer_lmi(plant, Dc=0.1, Lambda1=0.1, Lambda2=5000.0, Xi1=1.0, Xi2=1000.0, gamma=10.0, solver=solver)
    t1 = time.perf_counter()
    phs_obsf.feedback_lmi(plant, obs, Dc=0.1, Gamma1=0.001, Gamma2=1000.0, Delta1=0.002, Delta2=1.0, solver=solver)
    t2 = time.perf_counter()
    return t1 - t0, t2 - t1


def main():
    runs = int(sys.argv[1]) if len(sys.argv) > 1 else 3
    plant = beam(10)
    out = {"runs": runs}
    # The Rust bench runs max(2·runs + 1, 5) structured pairs and `runs` Clarabel pairs.
    for solver, k in [("structured", max(2 * runs + 1, 5)), ("clarabel", runs)]:
        t = [pair(plant, solver) for _ in range(k)]
        out[solver] = {
            "corollary1_s": statistics.median(a for a, _ in t),
            "corollary2_s": statistics.median(b for _, b in t),
            "total_s": statistics.median(a + b for a, b in t),
        }
    print(json.dumps(out))


if __name__ == "__main__":
    main()

#!/usr/bin/env python3
"""cvxpy + Clarabel baseline for the two beam SDPs of `benches/design.rs`.

Reads the JSON written by the Rust bench (A_D, C, B, L and the parameters of Corollary 1,
dual form, and Corollary 2, eq. (14)), poses the same LMIs in cvxpy (paper form, strict
inequalities with the same relative margin 1e-6 of the box width), solves each `runs` times
with Clarabel and prints one JSON line: median wall-clock seconds of `prob.solve` (cvxpy
canonicalization + Clarabel) and of Clarabel alone, with the statuses.

Usage: python3 cvxpy_baseline.py INPUT.json
"""
import json
import statistics
import sys
import time

import cvxpy as cp
import numpy as np


def sym(m):
    return 0.5 * (m + m.T)


def corollary1_dual(d, eps):
    a_d = np.array(d["A_D"])
    c = np.array(d["C"])
    n, m = a_d.shape[0], c.shape[0]
    ap = a_d.T  # dual: A -> A_D^T, B -> C^T
    bp = c.T
    u, _, _ = np.linalg.svd(bp)
    b_perp = u[:, m:].T  # orthonormal annihilator of C^T
    e = b_perp @ ap
    l1i = np.linalg.inv(np.array(d["Lambda1"]))
    l2i = np.linalg.inv(np.array(d["Lambda2"]))
    xi1 = np.array(d["Xi1"])
    xi2 = np.array(d["Xi2"])
    x = cp.Variable((n, n), symmetric=True)
    mm = -(e @ x @ b_perp.T + b_perp @ x @ e.T)
    mm = 0.5 * (mm + mm.T)
    wl = l1i - l2i
    wx = xi2 - xi1
    cons = [
        x - l2i >> eps * wl,
        l1i - x >> eps * wl,
        mm - xi1 >> eps * wx,
        xi2 - mm >> eps * wx,
    ]
    return cp.Problem(cp.Minimize(0), cons)


def corollary2(d, eps):
    a_d = np.array(d["A_D"])
    c = np.array(d["C"])
    b = np.array(d["B"])
    l = np.array(d["L"])
    n = a_d.shape[0]
    al = a_d - l @ c
    g1 = np.array(d["Gamma1"])
    g2 = np.array(d["Gamma2"])
    d1i = np.linalg.inv(np.array(d["Delta1"]))
    d2i = np.linalg.inv(np.array(d["Delta2"]))
    x = cp.Variable((n, n), symmetric=True)
    k0 = sym(b @ l.T + l @ b.T) * 2.0 / 2.0
    rc2 = k0 - (al @ x + x @ al.T)  # 2 R_c
    rc2 = 0.5 * (rc2 + rc2.T)
    wg = 2.0 * (g2 - g1)
    wd = d1i - d2i
    cons = [
        rc2 - 2.0 * g1 >> eps * wg,
        2.0 * g2 - rc2 >> eps * wg,
        x - d2i >> eps * wd,
        d1i - x >> eps * wd,
    ]
    return cp.Problem(cp.Minimize(0), cons)


def timed(build, d, runs):
    wall, solver, status = [], [], None
    for _ in range(runs):
        prob = build(d, 1e-6)
        t0 = time.perf_counter()
        prob.solve(solver=cp.CLARABEL)
        wall.append(time.perf_counter() - t0)
        solver.append(prob.solver_stats.solve_time or float("nan"))
        status = prob.status
    return {
        "median_wall_s": statistics.median(wall),
        "median_clarabel_s": statistics.median(solver),
        "status": status,
    }


def main():
    with open(sys.argv[1]) as f:
        d = json.load(f)
    runs = int(d.get("runs", 3))
    out = {
        "cvxpy": cp.__version__,
        "corollary1": timed(corollary1_dual, d, runs),
        "corollary2": timed(corollary2, d, runs),
    }
    print(json.dumps(out))


if __name__ == "__main__":
    main()

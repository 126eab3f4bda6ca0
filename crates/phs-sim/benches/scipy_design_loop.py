"""SciPy baseline on a config's own closed loop: the plant exported by
`xtask export --model plant` and one design of a `xtask design --out` file, interconnected by the
OBSF law (u = -K x_hat - D_c y, observer x_hat' = (A - B D_c C - L C) x_hat + B u + (L + B D_c) y),
simulated with the implicit midpoint rule and a sparse LU factorized once (the loop of
scipy_baseline.py, which this script calls).

Usage: python3 scipy_design_loop.py PLANT.json DESIGNS.json NAME STEPS DT [REPS]

The initial state is the plant's first column of B scaled to 0.01 (the loop's cost does not depend
on it); the timing printed is that of the loop alone, as for the Rust side."""
import json
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import scipy_baseline  # noqa: E402


def closed_loop(plant, d):
    ap, bp, cp = (np.array(plant[k]) for k in ("A", "B", "C"))
    a, b, c, k, l, dc = (np.array(d[x]) for x in ("A", "B", "C", "K", "L", "Dc"))
    f = a - b @ dc @ c - l @ c
    top = np.hstack([ap - bp @ dc @ cp, -bp @ k])
    bottom = np.hstack([l @ cp, f - b @ k])
    return np.vstack([top, bottom])


def main(plant_path, design_path, name, steps, dt, reps):
    plant = json.load(open(plant_path))
    design = json.load(open(design_path))["designs"][name]
    acl = closed_loop(plant, design)
    z0 = np.zeros(acl.shape[0])
    z0[: len(plant["B"])] = 0.01 * np.array(plant["B"])[:, 0]
    ii, jj = np.nonzero(acl)
    with tempfile.NamedTemporaryFile("w", suffix=".txt", delete=False) as f:
        f.write("%d %d %r\n%d\n" % (acl.shape[0], steps, float(dt), len(ii)))
        for i, j in zip(ii, jj):
            f.write("%d %d %r\n" % (i, j, float(acl[i, j])))
        f.write(" ".join(repr(float(v)) for v in z0) + "\n")
    print("closed loop %s: n = %d, nnz = %d" % (name, acl.shape[0], len(ii)))
    try:
        scipy_baseline.main(f.name, reps)
    finally:
        os.unlink(f.name)


if __name__ == "__main__":
    a = sys.argv
    main(a[1], a[2], a[3], int(a[4]), float(a[5]), int(a[6]) if len(a) > 6 else 3)

"""Reference pole placements by scipy.signal.place_poles for crates/phs-lmi/tests/placement.rs.

Writes place_poles_scipy.json next to this file: for each case the pair (A, B), the requested
poles as [re, im], scipy's gain K (A - B K has the poles) and the 2-norm condition number of
scipy's eigenvector matrix with unit columns.

    python3 -m venv /tmp/venv && /tmp/venv/bin/pip install scipy
    /tmp/venv/bin/python crates/phs-lmi/tests/data/place_poles_scipy.py
"""

import json
import os

import numpy as np
import scipy
from scipy.signal import place_poles


def case(name, a, b, poles, method):
    res = place_poles(a, b, np.array(poles), method=method)
    x = res.X / np.linalg.norm(res.X, axis=0)
    return {
        "name": name,
        "method": method,
        "A": a.tolist(),
        "B": b.tolist(),
        "poles": [[float(p.real), float(p.imag)] for p in poles],
        "K": res.gain_matrix.tolist(),
        "cond": float(np.linalg.cond(x)),
        "computed_poles": [[float(p.real), float(p.imag)] for p in res.computed_poles],
    }


def main():
    rng = np.random.default_rng(20231217)
    cases = []
    a = rng.uniform(-1, 1, (4, 4))
    b = rng.uniform(-1, 1, (4, 1))
    cases.append(case("n4_m1", a, b, [-1 + 2j, -1 - 2j, -2.0, -3.0], "YT"))
    a = rng.uniform(-1, 1, (5, 5))
    b = rng.uniform(-1, 1, (5, 2))
    cases.append(case("n5_m2_real", a, b, [-1.0, -2.0, -3.0, -4.0, -5.0], "YT"))
    cases.append(case("n5_m2_real_knv0", a, b, [-1.0, -2.0, -3.0, -4.0, -5.0], "KNV0"))
    a = rng.uniform(-1, 1, (6, 6))
    b = rng.uniform(-1, 1, (6, 2))
    cases.append(
        case("n6_m2_complex", a, b, [-1 + 1j, -1 - 1j, -2 + 3j, -2 - 3j, -0.5, -4.0], "YT")
    )
    a = rng.uniform(-1, 1, (8, 8))
    b = rng.uniform(-1, 1, (8, 3))
    cases.append(
        case(
            "n8_m3_complex",
            a,
            b,
            [-1 + 1j, -1 - 1j, -2 + 0.5j, -2 - 0.5j, -3 + 2j, -3 - 2j, -1.5, -2.5],
            "YT",
        )
    )
    out = {
        "generator": "crates/phs-lmi/tests/data/place_poles_scipy.py",
        "scipy": scipy.__version__,
        "numpy": np.__version__,
        "cases": cases,
    }
    path = os.path.join(os.path.dirname(os.path.abspath(__file__)), "place_poles_scipy.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
        f.write("\n")


if __name__ == "__main__":
    main()

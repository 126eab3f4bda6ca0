"""SciPy baseline for the phs-sim benchmark: the same implicit-midpoint loop
(I - dt/2 A) z_{k+1} = (I + dt/2 A) z_k with a sparse LU (SuperLU) factorized once.
Input file (written by benches/closed_loop.rs): "n steps dt", nnz, nnz lines "i j v", z0.
Optional second argument: the number of timed runs (default 3). Prints per-run times, "scipy_median_s <t>", "scipy_cpu_median_s <t>" (thread CPU time) and
"final <z>"."""
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla


def main(path, reps):
    with open(path) as f:
        n, steps, dt = f.readline().split()
        n, steps, dt = int(n), int(steps), float(dt)
        nnz = int(f.readline())
        ij = np.array([f.readline().split() for _ in range(nnz)], dtype=float)
        z0 = np.array(f.readline().split(), dtype=float)
    a = sp.csc_matrix((ij[:, 2], (ij[:, 0].astype(int), ij[:, 1].astype(int))), shape=(n, n))
    h = 0.5 * dt
    eye = sp.identity(n, format="csc")
    lu = spla.splu((eye - h * a).tocsc())
    mplus = (eye + h * a).tocsr()
    times = []
    cpu = []
    for _ in range(reps):
        z = z0.copy()
        t0 = time.perf_counter()
        c0 = time.thread_time()
        for _ in range(steps):
            z = lu.solve(mplus @ z)
        times.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
    mid = len(times) // 2
    print("scipy splu loop, %d steps: runs %s; thread CPU time median %.2f s"
          % (steps, ["%.3f" % t for t in times], sorted(cpu)[mid]))
    print("scipy_median_s %.6f" % sorted(times)[mid])
    print("scipy_cpu_median_s %.6f" % sorted(cpu)[mid])
    print("final " + " ".join("%.17e" % v for v in z))


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else 3)

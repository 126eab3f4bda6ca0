"""Smoke test of an installed phs_obsf (run by .ci/run in fresh virtual environments): import,
a design with its certificate, eigenvalues against NumPy, a closed-loop simulation.

`--no-rust` also asserts that neither cargo nor rustc is reachable on PATH, for the run that
shows the wheel works on a machine without a Rust toolchain."""

import shutil
import sys

import numpy as np

import phs_obsf

if "--no-rust" in sys.argv:
    for tool in ("cargo", "rustc"):
        assert shutil.which(tool) is None, f"{tool} is on PATH: {shutil.which(tool)}"

J = np.array([[0.0, 1.0], [-1.0, 0.0]])
plant = phs_obsf.LinearPhs(J, np.diag([0.0, 0.1]), np.eye(2), np.array([[0.0], [1.0]]), Dc=0.5)
obs = phs_obsf.observer_lqe(plant, Qbar=1.0, Rbar=1.0)
ctl = phs_obsf.feedback_lmi(plant, obs, Gamma1=1e-3, Gamma2=1e3, Delta1=1e-2, Delta2=1e2)
assert ctl.certificate["pass"], ctl.certificate
Ad = plant.A - plant.B @ plant.Dc @ plant.C
A_cl = np.block([[Ad, -plant.B @ ctl.K], [ctl.L @ plant.C, ctl.Ac]])
np.testing.assert_allclose(ctl.E, np.sort_complex(np.linalg.eigvals(A_cl)), rtol=1e-9)
run = phs_obsf.simulate(plant, ctl, x0=[1.0, 0.0], t=np.linspace(0, 30, 301), settle_signal="x0")
assert run["summary"]["settled"] and run["energy"]["final"] < 1e-6 * run["energy"]["initial"]
try:
    phs_obsf.LinearPhs(J, np.eye(3), np.eye(2), np.ones((2, 1)))
except phs_obsf.ShapeError as e:
    assert isinstance(e, ValueError) and "R has shape (3, 3), expected (2, 2)" in str(e)
else:
    raise AssertionError("no ShapeError")
print(f"phs_obsf {phs_obsf.__version__} from {phs_obsf.__file__}: certified, E = {np.round(ctl.E, 4)}, "
      f"settled in {run['summary']['settling_time']:.2f} s")

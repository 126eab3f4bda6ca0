"""D_c stored on the plant (not passed to every call) and the eigenvalues carried by the results
(as python-control's lqe returns E), against numpy.linalg.eigvals."""

import numpy as np
import pytest

import phs_obsf
from conftest import CONFIGS, chain

OBS = dict(Lambda1=0.01, Lambda2=1e4, Xi1=0.01, Xi2=1e3, gamma=10.0)
FB = dict(Gamma1=1e-3, Gamma2=1e3, Delta1=1e-3, Delta2=10.0)


def sorted_eigvals(M):
    return np.sort_complex(np.linalg.eigvals(M))


@pytest.fixture(scope="module")
def plant():
    return phs_obsf.LinearPhs(*chain(), Dc=0.5)


def test_dc_is_stored_and_used_by_every_design(plant):
    assert np.array_equal(plant.Dc, [[0.5]])
    bare = phs_obsf.LinearPhs(*chain())
    assert bare.Dc is None
    Qbar = np.eye(8) + 10 * plant.C.T @ plant.C
    # The stored D_c gives the same bits as passing it to each call.
    for stored, given in [
        (phs_obsf.observer_lqe(plant, Qbar=Qbar, Rbar=1.0), phs_obsf.observer_lqe(bare, Dc=0.5, Qbar=Qbar, Rbar=1.0)),
        (phs_obsf.observer_lmi(plant, **OBS), phs_obsf.observer_lmi(bare, Dc=0.5, **OBS)),
        (phs_obsf.observer_place(plant, [-1, -2, -3, -4, -5, -6, -7, -8]),
         phs_obsf.observer_place(bare, [-1, -2, -3, -4, -5, -6, -7, -8], Dc=0.5)),
    ]:
        assert np.array_equal(stored.L, given.L) and np.array_equal(stored.Dc, [[0.5]])
    obs = phs_obsf.observer_lqe(plant, Qbar=Qbar, Rbar=1.0)
    a = phs_obsf.feedback_lmi(plant, obs, **FB)
    b = phs_obsf.feedback_lmi(bare, obs.L, Dc=0.5, **FB)
    assert np.array_equal(a.K, b.K) and np.array_equal(a.Dc, [[0.5]])
    c = phs_obsf.feedback_constructive(plant, obs, **dict(FB, Gamma1=0.0, Delta1=1e-4, Delta2=1e3))
    assert c.certificate["pass"]


def test_dc_is_needed_somewhere_and_must_match_the_gain(plant):
    bare = phs_obsf.LinearPhs(*chain())
    with pytest.raises(phs_obsf.ParameterError, match=r"Dc is needed: store it on the plant"):
        phs_obsf.observer_lqe(bare, Qbar=1.0, Rbar=1.0)
    obs = phs_obsf.observer_lqe(plant, Qbar=1.0, Rbar=1.0)
    with pytest.raises(phs_obsf.ParameterError, match=r"designed with Dc = \[\[0.5\]\], this design uses Dc = \[\[1.0\]\]"):
        phs_obsf.feedback_lmi(plant, obs, Dc=1.0, **FB)
    with pytest.raises(phs_obsf.ParameterError, match="positive definite"):
        phs_obsf.LinearPhs(*chain(), Dc=-0.5)
    with pytest.raises(phs_obsf.ShapeError, match=r"^Dc has shape \(2, 2\), expected \(1, 1\)$"):
        phs_obsf.LinearPhs(*chain(), Dc=np.eye(2))


def test_a_config_plant_carries_the_config_dc():
    beam = phs_obsf.LinearPhs.from_config(CONFIGS / "timoshenko.toml")
    cfg = phs_obsf.Config(CONFIGS / "timoshenko.toml")
    assert np.array_equal(beam.Dc, cfg.plant.Dc) and beam.Dc.shape == (2, 2)
    g = phs_obsf.observer_lqe(beam, Qbar=1.0, Rbar=1.0)
    assert np.array_equal(g.Dc, beam.Dc)


def test_observer_eigenvalues_equal_numpy(plant):
    Ad = plant.A - plant.B @ plant.Dc @ plant.C
    for g in [
        phs_obsf.observer_lqe(plant, Qbar=1.0, Rbar=1.0),
        phs_obsf.observer_lmi(plant, **OBS),
        phs_obsf.observer_place(plant, [-1 + 1j, -1 - 1j, -2, -3, -4, -5, -6, -7]),
    ]:
        assert g.E.dtype == np.complex128 and g.E.shape == (8,)
        np.testing.assert_array_equal(g.E, np.sort_complex(g.E))
        np.testing.assert_allclose(g.E, sorted_eigvals(Ad - g.L @ plant.C), rtol=1e-10, atol=1e-12)
        # The certificate's error-dynamics margin is the slowest of them.
        assert -g.E.real.max() == pytest.approx(g.certificate["error_dynamics"]["margin"], rel=1e-9)


def test_controller_eigenvalues_equal_numpy(plant):
    obs = phs_obsf.observer_lmi(plant, **OBS)
    ctl = phs_obsf.feedback_lmi(plant, obs, **FB)
    A, B, C = plant.A, plant.B, plant.C
    Ad = A - B @ ctl.Dc @ C
    A_cl = np.block([[Ad, -B @ ctl.K], [ctl.L @ C, ctl.Ac]])
    assert ctl.E.shape == (16,) and ctl.E_observer.shape == (8,)
    np.testing.assert_allclose(ctl.E, sorted_eigvals(A_cl), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(ctl.E_observer, sorted_eigvals(Ad - ctl.L @ C), rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(ctl.E_observer, obs.E, rtol=1e-12, atol=1e-14)
    np.testing.assert_array_equal(ctl.closed_loop().poles(), ctl.E)
    # The closed-loop spectrum is the union of the observer's and A_D - B K's (separation).
    np.testing.assert_allclose(
        ctl.E, np.sort_complex(np.concatenate([obs.E, np.linalg.eigvals(Ad - B @ ctl.K)])), rtol=1e-8, atol=1e-10
    )

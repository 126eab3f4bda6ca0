"""The design functions against independent references: SciPy's CARE, and every certificate
recomputed here in NumPy from the returned matrices."""

import numpy as np
import pytest
import scipy.linalg as sla

import phs_obsf

DC = 0.5
OBS = dict(Lambda1=0.01, Lambda2=1e4, Xi1=0.01, Xi2=1e3, gamma=10.0)
FB = dict(Gamma1=1e-3, Gamma2=1e3, Delta1=1e-3, Delta2=10.0)


def damped(p, dc=DC):
    Dc = dc * np.eye(p.m) if np.isscalar(dc) else dc
    return p.A - p.B @ Dc @ p.C


def min_eig(M):
    return np.linalg.eigvalsh(0.5 * (M + M.T)).min()


def hurwitz_margin(A):
    return -np.linalg.eigvals(A).real.max()


@pytest.fixture(scope="module")
def lqe(chain_plant):
    C = chain_plant.C
    return phs_obsf.observer_lqe(chain_plant, Dc=DC, Qbar=np.eye(8) + 10 * C.T @ C, Rbar=1.0)


def test_lqe_gain_equals_scipy_care(chain_plant, lqe):
    p = chain_plant
    Ad, C = damped(p), p.C
    Qbar, Rbar = np.eye(8) + 10 * C.T @ C, np.eye(1)
    P = sla.solve_continuous_are(Ad.T, C.T, Qbar, Rbar)
    L = P @ C.T @ np.linalg.inv(Rbar)
    assert lqe.method == "LQE"
    np.testing.assert_allclose(lqe.P, P, rtol=1e-9, atol=1e-12 * np.abs(P).max())
    np.testing.assert_allclose(lqe.L, L, rtol=1e-9, atol=1e-12 * np.abs(L).max())
    cert = lqe.certificate
    assert cert["pass"] and cert["riccati_residual"] < 1e-10
    assert cert["error_dynamics"]["margin"] == pytest.approx(hurwitz_margin(Ad - lqe.L @ C), rel=1e-8)


def test_lqe_gain_equals_scipy_care_on_the_beam(beam):
    Ad, C = damped(beam, beam.Dc), beam.C
    o = beam.outputs
    Qbar = 1000 * o["C_w"].T @ o["C_w"] + 1000 * o["C_phi"].T @ o["C_phi"] + 100 * (o["C_1"].T @ o["C_1"] + o["C_2"].T @ o["C_2"])
    g = phs_obsf.observer_lqe(beam, Dc=beam.Dc, Qbar=Qbar, Rbar=1.0, Nbar=0)
    P = sla.solve_continuous_are(Ad.T, C.T, Qbar, np.eye(2))
    np.testing.assert_allclose(g.L, P @ C.T, rtol=1e-7, atol=1e-9 * np.abs(g.L).max())


def check_observer_lmi(p, g, params, dc=DC):
    """Corollary 1 (dual) recomputed: A_D^T - C^T L^T = (Jd - Rd) Qd, Λ₁ ≺ Qd ≺ Λ₂, Rd ⪰ 0,
    A_D - LC Hurwitz."""
    n = p.n
    Ad, C = damped(p, dc), p.C
    d = g.dual
    Jd, Rd, Qd = d["Jd"], d["Rd"], d["Qd"]
    lhs = Ad.T - C.T @ g.L.T
    res = np.linalg.norm(lhs - (Jd - Rd) @ Qd) / np.linalg.norm(Ad)
    assert res < 1e-8
    assert g.certificate["matching_residual"] == pytest.approx(res, rel=1e-3, abs=1e-13)
    assert np.linalg.norm(Jd + Jd.T) <= 1e-10 * np.linalg.norm(Jd)
    assert min_eig(Rd) >= -1e-9 * np.abs(Rd).max()
    L1, L2 = params["Lambda1"] * np.eye(n), params["Lambda2"] * np.eye(n)
    assert min_eig(Qd - L1) > 0 and min_eig(L2 - Qd) > 0
    by_name = {b["name"]: b for b in g.certificate["bounds"]}
    b = next(v for k, v in by_name.items() if k.startswith("Qd") and "Lambda1" in k)
    assert b["min_eig"] == pytest.approx(min_eig(Qd - L1), rel=1e-6, abs=1e-10)
    m = hurwitz_margin(Ad - g.L @ C)
    assert m > 0
    assert g.certificate["error_dynamics"]["margin"] == pytest.approx(m, rel=1e-8)


def check_controller(p, ctl, params, dc=DC):
    """Corollary 2 recomputed: A_D - LC - BK = (Jc - Rc)Qc, K = Bcᵀ Qc, Bc = L, Γ₁ ⪯ Rc ⪯ Γ₂,
    Δ₁ ⪯ Qc ⪯ Δ₂, A_c, A_D - LC and the closed loop Hurwitz."""
    n = p.n
    Ad, B, C = damped(p, dc), p.B, p.C
    L, K, Jc, Rc, Qc, Bc = ctl.L, ctl.K, ctl.Jc, ctl.Rc, ctl.Qc, ctl.Bc
    assert np.array_equal(Bc, L)
    res = np.linalg.norm(Ad - L @ C - B @ K - (Jc - Rc) @ Qc) / np.linalg.norm(Ad)
    assert res < 1e-8
    cert = ctl.certificate
    assert cert["pass"] and cert["failures"] == []
    assert cert["matching_residual"] == pytest.approx(res, rel=1e-3, abs=1e-13)
    assert np.linalg.norm(K - Bc.T @ Qc) <= 1e-9 * np.linalg.norm(K)
    assert np.allclose(ctl.Ac, (Jc - Rc) @ Qc, rtol=1e-12, atol=1e-12 * np.abs(ctl.Ac).max())
    assert np.linalg.norm(Jc + Jc.T) <= 1e-10 * np.linalg.norm(Jc)
    eye = np.eye(n)
    G1, G2, D1, D2 = (params[k] * eye if np.isscalar(params[k]) else params[k] for k in ("Gamma1", "Gamma2", "Delta1", "Delta2"))
    tol = 1e-7
    assert min_eig(Rc - G1) >= -tol * np.abs(G2 - G1).max()
    assert min_eig(G2 - Rc) >= -tol * np.abs(G2 - G1).max()
    assert min_eig(Qc - D1) >= -tol * np.abs(D2 - D1).max()
    assert min_eig(D2 - Qc) >= -tol * np.abs(D2 - D1).max()
    by_name = {b["name"]: b for b in cert["bounds"]}
    for name, M in [("Rc - Gamma1", Rc - G1), ("Qc - Delta1", Qc - D1)]:
        assert by_name[name]["min_eig"] == pytest.approx(min_eig(M), rel=1e-6, abs=1e-9 * np.abs(M).max())
    A_cl = np.block([[Ad, -B @ K], [L @ C, ctl.Ac]])
    np.testing.assert_array_equal(ctl.closed_loop().A, A_cl)
    margins = {h["name"]: h["margin"] for h in cert["hurwitz"]}
    for M in (ctl.Ac, Ad - L @ C, A_cl):
        mm = hurwitz_margin(M)
        assert mm > 0
        assert any(v == pytest.approx(mm, rel=1e-7) for v in margins.values())


@pytest.fixture(scope="module")
def lmi_gain(chain_plant):
    return phs_obsf.observer_lmi(chain_plant, Dc=DC, **OBS)


def test_observer_lmi_certificate_recomputed(chain_plant, lmi_gain):
    assert lmi_gain.method == "Corollary 1 (dual)" and lmi_gain.P is None
    assert lmi_gain.solver["status"] in ("Solved", "AlmostSolved")
    check_observer_lmi(chain_plant, lmi_gain, OBS)


def test_observer_lmi_structured_backend(chain_plant):
    g = phs_obsf.observer_lmi(chain_plant, Dc=DC, solver="structured", **OBS)
    check_observer_lmi(chain_plant, g, OBS)


@pytest.mark.parametrize("backend", ["clarabel", "structured"])
def test_feedback_lmi_certificate_recomputed(chain_plant, lqe, backend):
    ctl = phs_obsf.feedback_lmi(chain_plant, lqe, Dc=DC, solver=backend, **FB)
    assert ctl.method == "Corollary 2 (SDP)"
    check_controller(chain_plant, ctl, FB)


def test_feedback_constructive_certificate_recomputed(chain_plant, lmi_gain):
    params = dict(Gamma1=0.0, Gamma2=1e3, Delta1=1e-4, Delta2=1e3)
    ctl = phs_obsf.feedback_constructive(chain_plant, lmi_gain.L, Dc=DC, **params)
    assert ctl.method == "Corollary 2 (constructive)"
    assert np.allclose(ctl.Rc, ctl.alpha / 2 * np.eye(8), rtol=0, atol=1e-12 * ctl.alpha)
    check_controller(chain_plant, ctl, params)
    mid = phs_obsf.feedback_constructive(chain_plant, lmi_gain.L, Dc=DC, alpha="midpoint", **params)
    assert mid.alpha != ctl.alpha
    given = phs_obsf.feedback_constructive(chain_plant, lmi_gain.L, Dc=DC, alpha=ctl.alpha, **params)
    assert np.array_equal(given.K, ctl.K)
    with pytest.raises(phs_obsf.ParameterError, match="alpha"):
        phs_obsf.feedback_constructive(chain_plant, lmi_gain.L, Dc=DC, alpha=1e9, **params)


def test_scalars_are_multiples_of_the_identity(chain_plant, lqe):
    n = chain_plant.n
    a = phs_obsf.feedback_lmi(chain_plant, lqe.L, Dc=DC, **FB)
    b = phs_obsf.feedback_lmi(chain_plant, lqe.L, Dc=np.array([[DC]]),
                              **{k: v * np.eye(n) for k, v in FB.items()})
    assert np.array_equal(a.K, b.K) and np.array_equal(a.Qc, b.Qc)
    # NumPy scalars and 0-d arrays are scalars too.
    c = phs_obsf.feedback_lmi(chain_plant, lqe.L, Dc=np.float32(DC),
                              **{k: np.array(v) for k, v in FB.items()})
    assert np.array_equal(a.K, c.K)


def test_parameter_errors(chain_plant, lqe):
    with pytest.raises(phs_obsf.ShapeError, match=r"^Gamma1 has shape \(3, 3\), expected \(8, 8\)$"):
        phs_obsf.feedback_lmi(chain_plant, lqe, Dc=DC, **dict(FB, Gamma1=np.eye(3)))
    with pytest.raises(phs_obsf.ParameterError, match="Gamma"):
        phs_obsf.feedback_lmi(chain_plant, lqe, Dc=DC, **dict(FB, Gamma1=1e4))
    with pytest.raises(phs_obsf.ShapeError, match=r"^L has shape \(8, 2\), expected \(8, 1\)$"):
        phs_obsf.feedback_lmi(chain_plant, np.ones((8, 2)), Dc=DC, **FB)
    with pytest.raises(phs_obsf.NonFiniteError, match="(?i)gamma = nan is not finite") as e:
        phs_obsf.observer_lmi(chain_plant, Dc=DC, **dict(OBS, gamma=float("nan")))
    assert isinstance(e.value, ValueError)
    with pytest.raises(phs_obsf.NonFiniteError, match=r"Delta1 has a non-finite entry inf at \(0, 0\)"):
        phs_obsf.feedback_lmi(chain_plant, lqe, Dc=DC, **dict(FB, Delta1=np.diag([np.inf] + [1.0] * 7)))
    with pytest.raises(phs_obsf.InputTypeError, match="bool") as e:
        phs_obsf.observer_lmi(chain_plant, Dc=DC, **dict(OBS, gamma=True))
    assert isinstance(e.value, TypeError)
    with pytest.raises(phs_obsf.ParameterError, match="solver"):
        phs_obsf.observer_lmi(chain_plant, Dc=DC, solver="mosek", **OBS)
    with pytest.raises(phs_obsf.ParameterError, match="Dc"):
        phs_obsf.observer_lqe(chain_plant, Dc=-1.0, Qbar=1.0, Rbar=1.0)
    with pytest.raises(phs_obsf.ParameterError, match="alpha"):
        phs_obsf.feedback_constructive(chain_plant, lqe, Dc=DC, alpha="centre", **FB)
    with pytest.raises(phs_obsf.InputTypeError, match="alpha"):
        phs_obsf.feedback_constructive(chain_plant, lqe, Dc=DC, alpha=None, **FB)
    with pytest.raises(TypeError):
        phs_obsf.observer_lmi(chain_plant, Dc=DC, Lambda1=0.1)  # missing keywords


def test_an_unstable_gain_is_a_design_error_not_a_model_error(chain_plant):
    L = -2.0 * np.ones((8, 1))
    assert np.linalg.eigvals(damped(chain_plant) - L @ chain_plant.C).real.max() > 0.1
    for design in (phs_obsf.feedback_lmi, phs_obsf.feedback_constructive):
        with pytest.raises(phs_obsf.DesignError, match="A_L = A_D − LC Hurwitz") as e:
            design(chain_plant, L, Dc=DC, **FB)
        assert not isinstance(e.value, phs_obsf.ModelError)
        assert e.value.failed == {} and e.value.designs == {}


def test_infeasible_carries_the_largest_margin(chain_plant, lqe):
    # Δ₁ far above what Q_c can reach with R_c ⪯ Γ₂ small: infeasible, margin reported.
    with pytest.raises(phs_obsf.Infeasible) as e:
        phs_obsf.feedback_lmi(chain_plant, lqe, Dc=DC, Gamma1=0.0, Gamma2=1e-6, Delta1=5.0, Delta2=10.0)
    err = e.value
    assert isinstance(err, phs_obsf.Error)
    assert err.problem.startswith("Corollary 2")
    assert err.max_margin is not None and err.max_margin <= 0
    assert f"{err.max_margin:.3e}"[:4] in str(err) or "τ" in str(err)


def test_to_statespace_poles_equal_the_rust_closed_loop(chain_plant, lqe):
    control = pytest.importorskip("control")
    ctl = phs_obsf.feedback_lmi(chain_plant, lqe, Dc=DC, **FB)
    cl = ctl.closed_loop()
    ss = cl.to_statespace()
    assert isinstance(ss, control.StateSpace)
    rust = np.sort_complex(cl.poles())
    py = np.sort_complex(ss.poles())
    np.testing.assert_allclose(py, rust, rtol=1e-9, atol=1e-12)
    margin = {h["name"]: h["margin"] for h in ctl.certificate["hurwitz"]}
    assert max(margin.values()) >= -rust.real.max() * (1 - 1e-9)
    c = ctl.to_statespace()
    np.testing.assert_allclose(np.sort_complex(c.poles()), np.sort_complex(np.linalg.eigvals(ctl.Ac)), rtol=1e-9)
    assert np.array_equal(c.D, ctl.Dc)
    p = chain_plant.to_statespace()
    np.testing.assert_allclose(np.sort_complex(p.poles()), np.sort_complex(np.linalg.eigvals(chain_plant.A)), rtol=1e-9, atol=1e-12)


def test_to_statespace_without_python_control(chain_plant, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "control", None)  # makes `import control` fail
    with pytest.raises(ImportError, match="pip install control"):
        chain_plant.to_statespace()

"""observer_place against independent references: the eigenvalues of A_D - LC computed here by
NumPy, and scipy.signal.place_poles on the dual pair (A_D^T, C^T)."""

import numpy as np
import pytest
import scipy.signal

import phs_obsf
from conftest import chain

DC = 0.5


def damped(p, dc=DC):
    return p.A - p.B @ (dc * np.eye(p.m)) @ p.C


def two_output_chain():
    """The chain of conftest with a second actuator/sensor on the first mass (m = 2)."""
    J, R, Q, B = chain()
    B2 = np.zeros((B.shape[0], 2))
    B2[:, 0] = B[:, 0]
    B2[4, 1] = 1.0  # momentum of the first mass
    return phs_obsf.LinearPhs(J, R, Q, B2)


def assert_poles(A, requested, rtol=1e-8):
    got = np.sort_complex(np.linalg.eigvals(A))
    want = np.sort_complex(np.asarray(requested, dtype=complex))
    assert np.all(np.abs(got - want) <= rtol * np.abs(want)), (got, want)


POLES_8 = [-1 + 1j, -1 - 1j, -1.5 + 0.5j, -1.5 - 0.5j, -2.0, -2.5, -3.0, -3.5]


def test_places_the_poles_on_the_two_output_chain():
    p = two_output_chain()
    # A mix of Python complex, float and int, with a real pole repeated m = 2 times.
    poles = [-1 + 2j, -1 - 2j, -2 + 0.5j, -2 - 0.5j, -3.0, -3.0, -4, -5.5]
    g = phs_obsf.observer_place(p, poles, Dc=DC)
    assert g.method == "pole placement"
    assert isinstance(g.L, np.ndarray) and g.L.shape == (8, 2)
    Ad, C = damped(p), p.C
    assert_poles(Ad - g.L @ C, poles)

    cert = g.certificate
    assert cert["pass"] and cert["method"] == "pole placement"
    pl = cert["placement"]
    assert [tuple(r) for r in pl["requested"]] == [(z.real, z.imag) for z in map(complex, poles)]
    achieved = np.array([complex(*a) for a in pl["achieved"]])
    # The achieved poles are the eigenvalues of A_D - LC, in the requested order.
    assert_poles(np.diag(achieved), poles)
    np.testing.assert_allclose(pl["distance"], np.abs(achieved - np.asarray(poles)), rtol=0, atol=1e-12)
    assert pl["max_relative_distance"] < 1e-8 and pl["tolerance"] == 1e-6
    assert pl["eigenvector_condition"] >= 1.0
    assert pl["iterations"] >= 1 and isinstance(pl["converged"], bool)
    assert cert["error_dynamics"]["margin"] == pytest.approx(-np.linalg.eigvals(Ad - g.L @ C).real.max(), rel=1e-8)


def test_gain_equals_scipy_place_poles_on_a_single_output_chain(chain_plant):
    p = chain_plant
    Ad, C = damped(p), p.C
    poles = np.array(POLES_8)  # a complex128 NumPy array
    g = phs_obsf.observer_place(p, poles, Dc=DC)
    assert_poles(Ad - g.L @ C, POLES_8)
    ref = scipy.signal.place_poles(Ad.T, C.T, poles).gain_matrix.T
    np.testing.assert_allclose(g.L, ref, rtol=1e-8, atol=1e-8 * np.abs(ref).max())
    # Distinct poles: the eigenvectors are unique up to scale, so the reported κ₂ is that of the
    # unit-column eigenvector matrix of the dual closed loop (A_D - LC)^T, where the placement
    # works in balanced coordinates (for this chain they give the same κ₂ as the original ones).
    w, V = np.linalg.eig((Ad - g.L @ C).T)
    kappa = np.linalg.cond(V / np.linalg.norm(V, axis=0))
    assert g.certificate["placement"]["eigenvector_condition"] == pytest.approx(kappa, rel=1e-6)


def test_real_poles_as_floats_and_dc_as_matrix(chain_plant):
    poles = [-1.0, -1.5, -2.0, -2.5, -3.0, -3.5, -4.0, -4.5]
    a = phs_obsf.observer_place(chain_plant, poles, Dc=DC)
    b = phs_obsf.observer_place(chain_plant, np.array(poles, dtype=np.float32), Dc=np.array([[DC]]))
    assert_poles(damped(chain_plant) - a.L @ chain_plant.C, poles)
    np.testing.assert_array_equal(a.L, b.L)


def test_a_pole_repeated_more_often_than_the_outputs_is_a_parameter_error(chain_plant):
    poles = [-1.0, -1.0] + POLES_8[2:]
    with pytest.raises(phs_obsf.ParameterError, match=r"requested 2 times but at most m = 1") as e:
        phs_obsf.observer_place(chain_plant, poles, Dc=DC)
    assert isinstance(e.value, ValueError)
    assert str(e.value).startswith("observer (pole placement): pole -1 + 0i")
    with pytest.raises(phs_obsf.ParameterError, match=r"requested 3 times but at most m = 2"):
        phs_obsf.observer_place(two_output_chain(), [-6.0] * 3 + POLES_8[:4] + [-2.0], Dc=DC)


@pytest.mark.parametrize(
    "poles, message",
    [
        (POLES_8[:7], r"7 poles requested for a system of order n = 8"),
        ([-1 + 1j, -1 + 1j] + POLES_8[2:], r"pole -1 \+ 1i appears 2 time\(s\) but its conjugate"),
        (POLES_8[:4] + [0.5] + POLES_8[5:], r"pole 0.5 \+ 0i is not stable"),
        (POLES_8[:4] + [float("nan")] + POLES_8[5:], r"pole 4 = NaN \+ 0i is not finite"),
    ],
)
def test_impossible_requests(chain_plant, poles, message):
    with pytest.raises(phs_obsf.ParameterError, match=message):
        phs_obsf.observer_place(chain_plant, poles, Dc=DC)


def test_pole_list_types(chain_plant):
    with pytest.raises(TypeError, match="poles: expected real or complex numbers"):
        phs_obsf.observer_place(chain_plant, ["-1"] * 8, Dc=DC)
    with pytest.raises(phs_obsf.ShapeError, match=r"poles has shape \(4, 2\), expected a 1-D list"):
        phs_obsf.observer_place(chain_plant, np.full((4, 2), -1.0), Dc=DC)


def test_iteration_and_tolerance_keywords(chain_plant):
    g = phs_obsf.observer_place(two_output_chain(), POLES_8, Dc=DC, max_iter=1, rtol=1e-3, pole_tol=1e-7)
    pl = g.certificate["placement"]
    assert pl["iterations"] == 1 and pl["tolerance"] == 1e-7
    with pytest.raises(TypeError, match="rtol: expected a real number"):
        phs_obsf.observer_place(chain_plant, POLES_8, Dc=DC, rtol=[1.0, 2.0])


def test_an_unobservable_pair_is_a_parameter_error():
    # Two uncoupled one-mass chains, sensor/actuator on the first only: the second is unobservable.
    import scipy.linalg as sla

    J1, R1, Q1, B1 = chain(N=1)
    B = np.vstack([B1, np.zeros_like(B1)])
    p = phs_obsf.LinearPhs(sla.block_diag(J1, J1), sla.block_diag(R1, R1), sla.block_diag(Q1, Q1), B)
    with pytest.raises(phs_obsf.ParameterError, match=r"\(A_D, C\) observable\) is not controllable"):
        phs_obsf.observer_place(p, [-1.0, -2.0, -3.0, -4.0], Dc=DC)

"""LinearPhs: validation (ModelError) and the NumPy input policy."""

import numpy as np
import pytest

import phs_obsf
from conftest import CONFIGS, chain


def test_matrices_round_trip():
    J, R, Q, B = chain()
    p = phs_obsf.LinearPhs(J, R, Q, B)
    assert (p.n, p.m) == (8, 1)
    for got, want in [(p.J, J), (p.R, R), (p.Q, Q), (p.B, B)]:
        assert got.dtype == np.float64 and got.flags.c_contiguous
        assert np.array_equal(got, want)
    assert np.array_equal(p.A, (J - R) @ Q)
    assert np.array_equal(p.C, B.T @ Q)
    x = np.arange(8.0)
    assert p.hamiltonian(list(x)) == pytest.approx(0.5 * x @ Q @ x, rel=1e-15)


@pytest.mark.parametrize(
    "which, bad, needle",
    [
        ("J", lambda J: J + np.eye(len(J)) * 0.1, "not skew-symmetric"),
        ("R", lambda R: -np.eye(len(R)), "not positive semidefinite"),
        ("Q", lambda Q: -Q, "not positive definite"),
        ("B", lambda B: np.hstack([B, B]), "rank"),
    ],
)
def test_structure_violations_raise_model_error(which, bad, needle):
    mats = dict(zip("JRQB", chain()))
    mats[which] = bad(mats[which])
    with pytest.raises(phs_obsf.ModelError, match=needle) as e:
        phs_obsf.LinearPhs(**mats)
    assert isinstance(e.value, ValueError) and isinstance(e.value, phs_obsf.Error)


def test_wrong_shape_is_a_shape_error_with_one_message_format():
    J, R, Q, B = chain()
    cases = [
        (dict(J=J[0]), r"J has shape \(8,\), expected a 2-D array"),
        (dict(J=J[:, :7]), r"J has shape \(8, 7\), expected a square array"),
        (dict(R=R[:7, :7]), r"R has shape \(7, 7\), expected \(8, 8\)"),
        (dict(Q=Q[:, :7]), r"Q has shape \(8, 7\), expected \(8, 8\)"),
        (dict(B=B[:7]), r"B has shape \(7, 1\), expected \(8, 1\)"),
    ]
    for bad, message in cases:
        mats = dict(J=J, R=R, Q=Q, B=B)
        mats.update(bad)
        with pytest.raises(phs_obsf.ShapeError, match=f"^{message}$") as e:
            phs_obsf.LinearPhs(**mats)
        assert isinstance(e.value, ValueError) and isinstance(e.value, phs_obsf.Error)
    p = phs_obsf.LinearPhs(J, R, Q, B)
    with pytest.raises(phs_obsf.ShapeError, match=r"^x has shape \(7,\), expected \(8,\)$"):
        p.hamiltonian(np.zeros(7))


@pytest.mark.parametrize("value", [np.nan, np.inf, -np.inf])
def test_non_finite_entries_are_named(value):
    J, R, Q, B = chain()
    Q = Q.copy()
    Q[2, 3] = value
    with pytest.raises(phs_obsf.NonFiniteError, match=r"Q has a non-finite entry .* at \(2, 3\)") as e:
        phs_obsf.LinearPhs(J, R, Q, B)
    assert isinstance(e.value, ValueError) and isinstance(e.value, phs_obsf.Error)
    with pytest.raises(phs_obsf.NonFiniteError, match=r"x has a non-finite entry .* at \(1,\)"):
        phs_obsf.LinearPhs(*chain()).hamiltonian([0.0, value] + [0.0] * 6)


@pytest.mark.parametrize(
    "make, needle",
    [
        (lambda B: B.astype(bool), "boolean array"),
        (lambda B: B.astype(complex), "complex array"),
        (lambda B: B.astype(str), "strings"),
        (lambda B: [[1.0], [2.0, 3.0]] + [[0.0]] * 6, "cannot be read as an array"),
    ],
)
def test_non_real_dtypes_are_rejected(make, needle):
    J, R, Q, B = chain()
    with pytest.raises(phs_obsf.InputTypeError, match="B: " if "cannot" in needle else needle) as e:
        phs_obsf.LinearPhs(J, R, Q, make(B))
    assert isinstance(e.value, TypeError) and isinstance(e.value, phs_obsf.Error)


def test_conversions_integer_float32_lists_and_layouts():
    J, R, Q, B = chain(c=0.25)
    ref = phs_obsf.LinearPhs(J, R, Q, B)
    # Integer dtype, float32 (0.25 is exact in float32), nested lists.
    p = phs_obsf.LinearPhs(J.astype(np.int64), R.astype(np.float32), Q.tolist(), B.astype(np.int32))
    assert np.array_equal(p.A, ref.A)
    # Fortran order, a strided view and a negative-stride view hold the same values.
    big = np.zeros((16, 16))
    big[::2, ::2] = J
    Jv = big[::2, ::2]
    assert not Jv.flags.c_contiguous
    Qf = np.asfortranarray(Q)
    Bn = B[::-1][::-1]
    Rn = R[::-1, ::-1][::-1, ::-1]
    p = phs_obsf.LinearPhs(Jv, Rn, Qf, Bn)
    assert np.array_equal(p.A, ref.A) and np.array_equal(p.B, ref.B)
    # A genuinely reversed view is read as the reversed matrix.
    Jr = J[::-1, ::-1]
    p = phs_obsf.LinearPhs(Jr, R[::-1, ::-1], Q[::-1, ::-1], B[::-1])
    assert np.array_equal(p.J, np.ascontiguousarray(Jr))


@pytest.mark.parametrize("name", ["timoshenko", "timoshenko_nd20", "mems"])
def test_from_config_every_shipped_kind(name):
    p = phs_obsf.LinearPhs.from_config(CONFIGS / f"{name}.toml")
    assert p.n >= 3 and p.m >= 1
    assert p.Dc.shape == (p.m, p.m)
    assert np.allclose(p.J, -p.J.T)
    for rows in p.outputs.values():
        assert rows.shape[1] == p.n


def test_from_config_linear_and_string(tmp_path):
    J, R, Q, B = chain()
    fmt = lambda M: "[" + ", ".join("[" + ", ".join(repr(float(v)) for v in row) + "]" for row in M) + "]"
    (tmp_path / "c.toml").write_text(
        f'name = "c"\nDc = 1.0\n[model.linear]\nJ = {fmt(J)}\nR = {fmt(R)}\nQ = {fmt(Q)}\nB = {fmt(B)}\n'
    )
    p = phs_obsf.LinearPhs.from_config(tmp_path / "c.toml")
    assert np.array_equal(p.A, (J - R) @ Q)
    (tmp_path / "s.toml").write_text(
        'name = "s"\nDc = 0.5\n[model.string]\nT = 1.0\nrho = 1.0\na = 0.0\nb = 1.0\n'
        "design_n_d = 6\nplant_n_d = 12\n"
    )
    s = phs_obsf.LinearPhs.from_config(tmp_path / "s.toml")
    assert s.n == 12 and s.m == 1


def test_config_errors_name_file_line_and_key(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nDc = 1.0\n[model.linear]\nJ = [[0, 1], [1, 0]]\nR = [[0, 0], [0, 0]]\nQ = [[1, 0], [0, 1]]\nB = [[1], [0]]\n')
    with pytest.raises(phs_obsf.ConfigError, match="bad.toml") as e:
        phs_obsf.LinearPhs.from_config(bad)
    assert "skew" in str(e.value) and "J" in str(e.value)
    with pytest.raises(phs_obsf.ConfigError, match="missing.toml"):
        phs_obsf.LinearPhs.from_config(tmp_path / "missing.toml")

"""simulate(plant, controller, x0=..., t=...) against independent references: the linear closed
loop through python-control (exact discretization of the same loop, built here in NumPy from
the controller's matrices) and the nonlinear pendulum loop through scipy.integrate.solve_ivp;
and against the config pipeline (the same numbers as the scenarios of `cargo xtask simulate`)."""

import numpy as np
import pytest

import phs_obsf
from conftest import CONFIGS, DATA, chain

FB = dict(Gamma1=1e-3, Gamma2=1e3, Delta1=1e-3, Delta2=10.0)


@pytest.fixture(scope="module")
def chain_loop():
    plant = phs_obsf.LinearPhs(*chain(), Dc=0.5)
    C = plant.C
    obs = phs_obsf.observer_lqe(plant, Qbar=np.eye(8) + 10 * C.T @ C, Rbar=1.0)
    return plant, phs_obsf.feedback_lmi(plant, obs, **FB)


def closed_loop_matrix(plant, ctl):
    """The loop u = -K x_hat - D_c y, dx_hat/dt = A_c x_hat + B_c y (eq. (10)-(11)) on
    dx/dt = A x + B u, y = C x, written here from the controller's matrices."""
    A, B, C = plant.A, plant.B, plant.C
    return np.block([[A - B @ ctl.Dc @ C, -B @ ctl.K], [ctl.Bc @ C, ctl.Ac]])


def x0_chain():
    x0 = np.zeros(8)
    x0[3] = 0.5  # the last spring stretched, at rest
    return x0


def test_linear_loop_equals_python_control(chain_loop):
    control = pytest.importorskip("control")
    plant, ctl = chain_loop
    t = np.linspace(0.0, 20.0, 201)
    x0 = x0_chain()
    ref = control.initial_response(
        control.ss(closed_loop_matrix(plant, ctl), np.zeros((16, 1)), np.eye(16), np.zeros((16, 1))),
        T=t, X0=np.concatenate([x0, np.zeros(8)]),
    ).states.T
    errors = {}
    for dt in (1e-2, 5e-3):
        run = phs_obsf.simulate(plant, ctl, x0=x0, t=t, dt=dt)
        assert run["x"].shape == (201, 8) and run["xhat"].shape == (201, 8)
        np.testing.assert_allclose(run["t"], t, rtol=0, atol=1e-12)
        got = np.hstack([run["x"], run["xhat"]])
        errors[dt] = np.abs(got - ref).max() / np.abs(ref).max()
        # u = -K x_hat - D_c y and y = C x, from the recorded states.
        y = run["x"] @ plant.C.T
        np.testing.assert_allclose(run["y"], y, rtol=0, atol=1e-13)
        np.testing.assert_allclose(run["u"], -run["xhat"] @ ctl.K.T - y @ ctl.Dc.T, rtol=0, atol=1e-12)
    # The implicit midpoint rule, second order: measured 1.8e-4 and 4.5e-5 of max |x| (and
    # 1.1e-5 at dt = 2.5e-3); the ratio is 4 for a second-order method.
    assert errors[1e-2] < 3e-4 and errors[5e-3] < 7e-5
    assert 3.5 < errors[1e-2] / errors[5e-3] < 4.5


def test_energy_and_metrics_are_the_recorded_ones(chain_loop):
    plant, ctl = chain_loop
    # Recorded on every step (dt = the spacing), so the metrics see the samples seen here; the
    # loop settles at 57.3 s.
    t = np.linspace(0.0, 80.0, 8001)
    run = phs_obsf.simulate(plant, ctl, x0=x0_chain(), t=t, settle_signal="x3")
    x, H = run["x"], run["H"]
    np.testing.assert_allclose(H, 0.5 * np.einsum("ki,ij,kj->k", x, plant.Q, x), rtol=1e-13, atol=1e-16)
    assert run["energy"] == {"initial": H[0], "final": H[-1], "max": H.max()}
    s = run["signals"]["x3"]
    np.testing.assert_array_equal(s, x[:, 3])
    m, summary = run["metrics"], run["summary"]
    assert m["signal"] == "x3" and m["spec"]["target"] == 0.0
    # overshoot: beyond the target on the far side from s(0); in the signal's unit and as a
    # fraction of |s(0) - target|, the fraction also in the summary.
    over_abs = max(0.0, np.max(-s * np.sign(s[0])))
    assert m["overshoot_abs"] == pytest.approx(over_abs, rel=1e-12)
    assert m["overshoot"] == pytest.approx(over_abs / abs(s[0]), rel=1e-12)
    assert summary["overshoot"] == m["overshoot"]
    assert "overshoot_fraction" not in m
    # Settling: the last exit from the 2 % band, between two samples.
    band = 0.02 * abs(s[0])
    last_out = np.nonzero(np.abs(s) > band)[0].max()
    assert summary["settled"] and t[last_out] <= summary["settling_time"] <= t[last_out + 1]
    assert m["settling"] == {"status": "settled", "time": summary["settling_time"]}


def test_default_settle_signal_is_the_energy(chain_loop):
    plant, ctl = chain_loop
    run = phs_obsf.simulate(plant, ctl, x0=x0_chain(), t=np.linspace(0, 10, 101))
    assert run["metrics"]["signal"] == "H" and run["metrics"]["initial"] == run["H"][0]


def test_config_loop_equals_the_config_scenario():
    """The direct loop on a Config is the scenario `cargo xtask simulate` runs: same bits."""
    cfg = phs_obsf.Config(DATA / "chain.toml")
    designs = phs_obsf.design(cfg)
    scenario = phs_obsf.simulate(cfg, design=designs, scenarios=["obsf_lqe"])["obsf_lqe"]
    x0 = [0, 0, 0, 0.5, 0, 0, 0, 0]
    run = phs_obsf.simulate(cfg, designs["obsf_lqe"], x0=x0, t=np.linspace(0, 20, 201), dt=0.01)
    np.testing.assert_array_equal(run["t"], scenario["t"])
    for name in ["q4", "q4_hat", "u", "y", "H"]:
        np.testing.assert_array_equal(run["signals"][name], scenario["signals"][name], err_msg=name)
    assert run["metrics"] == scenario["metrics"] and run["summary"] == scenario["summary"]
    # The path works as the Config does.
    again = phs_obsf.simulate(DATA / "chain.toml", designs["obsf_lqe"], x0=x0, t=np.linspace(0, 20, 201), dt=0.01)
    np.testing.assert_array_equal(again["x"], run["x"])


def pendulum_reference(cfg, ctl, x0, t):
    """The pendulum of configs/pendulum.toml in closed loop, written here: H = p^2/(2 I) +
    m g0 l (1 - cos theta), J = [[0, 1], [-1, 0]], R = diag(0, b), g = (0, 1); the controller
    around (x*, u*, y*): u = u* - K dx_hat - D_c (y - y*), d(dx_hat)/dt = A_c dx_hat + B_c (y - y*)."""
    from scipy.integrate import solve_ivp

    m, l, g0, b = 1.0, 0.5, 9.81, 0.05
    I = m * l**2
    eq = cfg.equilibrium
    xs, us, ys = eq["x"], eq["u"], eq["y"]
    K, Dc, Ac, Bc = ctl.K, ctl.Dc, ctl.Ac, ctl.Bc

    def rhs(_, z):
        th, p, dxh = z[0], z[1], z[2:]
        grad = np.array([m * g0 * l * np.sin(th), p / I])
        y = np.array([grad[1]])
        u = us - K @ dxh - Dc @ (y - ys)
        dx = np.array([grad[1], -grad[0] - b * grad[1] + u[0]])
        return np.concatenate([dx, Ac @ dxh + Bc @ (y - ys)])

    z0 = np.concatenate([x0, -xs])  # observer_initial = "zero" default: x_hat(0) = 0
    sol = solve_ivp(rhs, (t[0], t[-1]), z0, t_eval=t, method="DOP853", rtol=1e-12, atol=1e-12)
    assert sol.success
    return sol.y[:2].T, sol.y[2:].T + xs


@pytest.fixture(scope="module")
def pendulum():
    cfg = phs_obsf.Config(CONFIGS / "pendulum.toml")
    return cfg, phs_obsf.design(cfg, names=["obsf"])["obsf"]


def test_nonlinear_loop_equals_solve_ivp(pendulum):
    cfg, ctl = pendulum
    assert cfg.nonlinear and cfg.equilibrium["states"] == ["theta", "p"]
    # The operating point, independently: theta* = 0.6, p* = 0, u* = m g0 l sin(theta*), y* = 0.
    np.testing.assert_allclose(cfg.equilibrium["x"], [0.6, 0.0], atol=1e-14)
    np.testing.assert_allclose(cfg.equilibrium["u"], [1.0 * 9.81 * 0.5 * np.sin(0.6)], rtol=1e-12)
    t = np.linspace(0.0, 10.0, 501)
    x0 = np.array([1.1, 0.0])
    xref, xhref = pendulum_reference(cfg, ctl, x0, t)
    errors = {}
    for dt in (2e-3, 1e-3):
        run = phs_obsf.simulate(cfg, ctl, x0=x0, t=t, dt=dt, xhat0=[0.0, 0.0])
        assert run["x"].shape == (501, 2)
        np.testing.assert_array_equal(run["x"][:, 0], run["signals"]["theta"])
        errors[dt] = max(np.abs(run["x"] - xref).max(), np.abs(run["xhat"] - xhref).max())
    # Discrete gradient + midpoint, second order: measured 7.5e-6 and 1.9e-6 (rad, N m s; 4.7e-7
    # at dt = 5e-4) against |x| <= 1.1.
    assert errors[1e-3] < 3e-6
    assert 3.5 < errors[2e-3] / errors[1e-3] < 4.5
    # The metrics of the config's settle signal (theta, towards theta* = 0.6).
    m = run["metrics"]
    assert m["signal"] == "theta" and m["spec"]["target"] == pytest.approx(0.6, abs=1e-14)
    assert run["summary"]["settled"]


def test_nonlinear_loop_equals_the_config_scenario(pendulum):
    cfg, ctl = pendulum
    scenario = phs_obsf.simulate(cfg, design={"obsf": ctl}, scenarios=["obsf"])["obsf"]
    # The scenario: x(0) = (1.1, 0), observer_initial = "equilibrium", dt = 1e-3, recorded
    # every 10 steps over 10 s.
    run = phs_obsf.simulate(cfg, ctl, x0=[1.1, 0.0], t=np.linspace(0, 10, 1001), dt=1e-3)
    for name in ["theta", "theta_hat", "p", "p_hat", "u", "y", "H", "tip_height"]:
        np.testing.assert_array_equal(run["signals"][name], scenario["signals"][name], err_msg=name)
    assert run["metrics"] == scenario["metrics"]
    np.testing.assert_array_equal(run["xhat"][0], cfg.equilibrium["x"])


def test_config_from_toml_and_from_dict_equal_the_file():
    text = (CONFIGS / "pendulum.toml").read_text()
    a = phs_obsf.Config(CONFIGS / "pendulum.toml")
    b = phs_obsf.Config.from_toml(text)
    assert str(b.path) == "<string>" and b.name == "pendulum"
    np.testing.assert_array_equal(a.plant.A, b.plant.A)
    tomllib = pytest.importorskip("tomllib")
    c = phs_obsf.Config.from_dict(tomllib.loads(text))
    np.testing.assert_array_equal(a.plant.A, c.plant.A)
    np.testing.assert_array_equal(a.equilibrium["u"], c.equilibrium["u"])
    with pytest.raises(phs_obsf.ConfigError, match="Dc"):
        phs_obsf.Config.from_toml(text.replace("Dc = 0.5", "Dc = -0.5"))
    with pytest.raises(phs_obsf.InputTypeError, match="tables"):
        phs_obsf.Config.from_dict({"name": None})


def test_bad_loop_arguments(chain_loop, pendulum):
    plant, ctl = chain_loop
    t = np.linspace(0, 1, 11)
    x0 = x0_chain()
    with pytest.raises(phs_obsf.ParameterError, match=r"evenly spaced from 0"):
        phs_obsf.simulate(plant, ctl, x0=x0, t=[0.0, 0.1, 0.3])
    with pytest.raises(phs_obsf.ParameterError, match="whole multiple of dt"):
        phs_obsf.simulate(plant, ctl, x0=x0, t=t, dt=0.03)
    with pytest.raises(phs_obsf.ShapeError, match=r"^x0 has shape \(7,\), expected \(8,\)$"):
        phs_obsf.simulate(plant, ctl, x0=x0[:7], t=t)
    with pytest.raises(phs_obsf.ShapeError, match=r"^t has shape \(11, 1\), expected a 1-D array$"):
        phs_obsf.simulate(plant, ctl, x0=x0, t=t[:, None])
    with pytest.raises(phs_obsf.NonFiniteError, match=r"x0 has a non-finite entry NaN at \(2,\)"):
        phs_obsf.simulate(plant, ctl, x0=np.where(np.arange(8) == 2, np.nan, x0), t=t)
    with pytest.raises(phs_obsf.ParameterError, match=r'settle_signal = "q9" is not recorded; .*`x3`'):
        phs_obsf.simulate(plant, ctl, x0=x0, t=t, settle_signal="q9")
    with pytest.raises(phs_obsf.ParameterError, match="needs x0"):
        phs_obsf.simulate(plant, ctl, t=t)
    with pytest.raises(phs_obsf.ParameterError, match="x0 is for simulate"):
        phs_obsf.simulate(DATA / "chain.toml", x0=x0)
    with pytest.raises(phs_obsf.ParameterError, match="settle_band is for simulate"):
        phs_obsf.simulate(DATA / "chain.toml", settle_band=0.05)
    with pytest.raises(phs_obsf.ParameterError, match="design and scenarios are for the scenarios"):
        phs_obsf.simulate(plant, ctl, x0=x0, t=t, scenarios=["obsf_lqe"])
    with pytest.raises(phs_obsf.InputTypeError, match="needs a Controller"):
        phs_obsf.simulate(plant)
    with pytest.raises(phs_obsf.InputTypeError, match="expected a phs_obsf.Controller"):
        phs_obsf.simulate(plant, "ctl", x0=x0, t=t)
    cfg, pctl = pendulum
    with pytest.raises(phs_obsf.ShapeError, match=r"controller.K has shape \(1, 2\), expected \(1, 8\)"):
        phs_obsf.simulate(plant, pctl, x0=x0, t=t)
    with pytest.raises(phs_obsf.ParameterError, match="steps"):
        phs_obsf.simulate(plant, ctl, x0=x0, t=np.linspace(0, 1e6, 3), dt=1e-3)

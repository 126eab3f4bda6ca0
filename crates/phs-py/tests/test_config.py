"""design / simulate / sweep from config files, against `cargo xtask design` bit for bit."""

import json
import threading
import time

import numpy as np
import pytest

import phs_obsf
from conftest import CONFIGS, DATA

MATRICES = ["A", "B", "C", "Dc", "L", "K", "Jc", "Rc", "Qc", "Bc"]


def drop_timings(v):
    """The record without wall times (the only entries that differ between two runs)."""
    if isinstance(v, dict):
        return {k: drop_timings(x) for k, x in v.items() if k != "seconds"}
    if isinstance(v, list):
        return [drop_timings(x) for x in v]
    return v


@pytest.mark.parametrize("config", [DATA / "chain.toml", CONFIGS / "timoshenko.toml"], ids=["chain", "timoshenko"])
def test_design_equals_xtask_bit_for_bit(config, xtask_design):
    ours = phs_obsf.design(config)
    theirs = xtask_design(config)["designs"]
    assert sorted(ours) == sorted(theirs)
    for name, ctl in ours.items():
        rec = theirs[name]
        for key in MATRICES:
            want = np.array(rec[key], dtype=np.float64)
            got = ctl.record[key]
            assert np.array_equal(np.array(got), want), f"{name}.{key}"
        # The NumPy attributes are the same bits as the record.
        for key in ["L", "K", "Jc", "Rc", "Qc", "Bc", "Dc"]:
            assert np.array_equal(getattr(ctl, key), np.array(rec[key])), f"{name}.{key} (attribute)"
        # Certificates, parameters and solver statuses: identical up to wall times. The JSON
        # round trip of xtask's floats is exact (shortest round-trip representation).
        mine = json.loads(json.dumps(ctl.record))
        assert drop_timings(mine) == drop_timings(rec), name


def test_design_failures_raise_with_the_passing_designs():
    with pytest.raises(phs_obsf.DesignError) as e:
        phs_obsf.design(CONFIGS / "mems.toml", names=["obsf_lqe", "obsf_lqe_relaxed"])
    err = e.value
    assert list(err.failed) == ["obsf_lqe"] and "infeasible" in err.failed["obsf_lqe"]
    assert list(err.designs) == ["obsf_lqe_relaxed"]
    assert err.designs["obsf_lqe_relaxed"].certificate["pass"]
    ok = phs_obsf.design(CONFIGS / "mems.toml", names=["obsf_lqe_relaxed"])
    assert list(ok) == ["obsf_lqe_relaxed"]


def test_simulate_with_and_without_designs(tmp_path, xtask_design):
    cfg = DATA / "chain.toml"
    runs = phs_obsf.simulate(cfg)
    assert sorted(runs) == ["feedthrough", "obsf_lqe"]
    r = runs["obsf_lqe"]
    t = r["t"]
    assert t.dtype == np.float64 and t[0] == 0.0 and t[-1] == pytest.approx(20.0)
    for k in ["q4", "q4_hat", "u", "y", "H"]:
        assert r["signals"][k].shape == t.shape, k
    assert r["metrics"]["signal"] == "q4"
    # The plant energy decays under OBSF (measured: 7.5 % of H(0) left at 20 s).
    H = r["signals"]["H"]
    assert H[-1] < 0.1 * H[0]
    # With designs given (the dict of design(), or xtask's JSON file) the series are identical.
    designs = phs_obsf.design(cfg)
    again = phs_obsf.simulate(cfg, design=designs, scenarios=["obsf_lqe"])
    assert np.array_equal(again["obsf_lqe"]["signals"]["q4"], r["signals"]["q4"])
    path = tmp_path / "d.json"
    path.write_text(json.dumps(xtask_design(cfg)))
    from_file = phs_obsf.simulate(cfg, design=str(path), scenarios=["obsf_lqe"])
    assert np.array_equal(from_file["obsf_lqe"]["signals"]["q4"], r["signals"]["q4"])


def test_simulate_errors(tmp_path, chain_plant):
    with pytest.raises(phs_obsf.SimulationError, match="no scenario `nope`"):
        phs_obsf.simulate(DATA / "chain.toml", scenarios=["nope"])
    with pytest.raises(TypeError, match="design"):
        phs_obsf.simulate(DATA / "chain.toml", design=42)


def test_sweep_same_numbers_for_any_jobs_and_resumes(tmp_path):
    cfg = DATA / "chain.toml"
    one = phs_obsf.sweep(cfg, name="delta1", jobs=1)
    two = phs_obsf.sweep(cfg, "feedback.lmi.Delta1.identity", [1e-4, 1e-3, 1e-2], scenario="obsf_lqe", jobs=2, out=tmp_path)
    assert [r["value"] for r in one] == [1e-4, 1e-3, 1e-2]
    for a, b in zip(one, two):
        assert a.get("error") is None, a.get("error")
        assert a["result"]["s"] == b["result"]["s"]
        assert a["result"]["design"] == b["result"]["design"]
    assert (tmp_path / "sweep_feedback.lmi.Delta1.identity.jsonl").exists()
    resumed = phs_obsf.sweep(cfg, name="delta1", jobs=2, out=tmp_path)
    assert [r["seconds"] for r in resumed] == [r["seconds"] for r in two]  # read back, not rerun
    with pytest.raises(phs_obsf.ConfigError, match="no sweep `x`"):
        phs_obsf.sweep(cfg, name="x")
    with pytest.raises(ValueError, match="jobs"):
        phs_obsf.sweep(cfg, name="delta1", jobs=0)


def test_the_gil_is_released_while_rust_runs():
    """A Python thread keeps running while a design runs in another thread."""
    ticks = []
    done = threading.Event()

    def ticker():
        while not done.is_set():
            ticks.append(time.perf_counter())
            time.sleep(0.002)

    th = threading.Thread(target=ticker)
    th.start()
    t0 = time.perf_counter()
    phs_obsf.design(CONFIGS / "timoshenko.toml", names=["obsf_lmi"])
    t1 = time.perf_counter()
    done.set()
    th.join()
    inside = [t for t in ticks if t0 < t < t1]
    # A call holding the GIL runs no bytecode, so it never hands the GIL over: no tick at all.
    # Released, the ticker runs (measured: 339 ticks in 2.8 s on the loaded 2-core machine).
    assert t1 - t0 > 0.05
    assert len(inside) >= max(10, (t1 - t0) / 0.05)

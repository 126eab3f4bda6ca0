"""Shared fixtures of the phs_obsf test suite (run by .ci/run after the Rust tests)."""

import os
import pathlib
import subprocess

import numpy as np
import pytest

import phs_obsf

ROOT = pathlib.Path(__file__).resolve().parents[3]
CONFIGS = ROOT / "configs"
DATA = pathlib.Path(__file__).resolve().parent / "data"


def chain(N=4, k=1.0, mass=1.0, c=0.05):
    """A chain of N masses and springs fixed to a wall, force on the last mass.

    State x = (spring elongations, momenta); H = 1/2 k |q|^2 + 1/(2 mass) |p|^2; J couples
    the elongation of spring i to the momenta of masses i-1 and i; R damps every mass."""
    D = np.eye(N) - np.eye(N, k=-1)  # q_i = z_i - z_{i-1}: dq/dt = D p / mass
    J = np.block([[np.zeros((N, N)), D], [-D.T, np.zeros((N, N))]])
    R = np.block([[np.zeros((N, N)), np.zeros((N, N))], [np.zeros((N, N)), c * np.eye(N)]])
    Q = np.block([[k * np.eye(N), np.zeros((N, N))], [np.zeros((N, N)), np.eye(N) / mass]])
    B = np.zeros((2 * N, 1))
    B[-1, 0] = 1.0
    return J, R, Q, B


@pytest.fixture(scope="session")
def chain_plant():
    return phs_obsf.LinearPhs(*chain())


@pytest.fixture(scope="session")
def beam():
    return phs_obsf.LinearPhs.from_config(CONFIGS / "timoshenko.toml")


@pytest.fixture(scope="session")
def xtask_design(tmp_path_factory):
    """`cargo xtask design --config CONFIG --out FILE`, parsed (cached per config)."""
    cache = {}

    def run(config):
        config = pathlib.Path(config)
        if config not in cache:
            out = tmp_path_factory.mktemp("xtask") / "design.json"
            env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
            subprocess.run(
                ["cargo", "xtask", "design", "--config", str(config), "--out", str(out)],
                cwd=ROOT, env=env, check=True, stdout=subprocess.DEVNULL,
            )
            import json

            cache[config] = json.loads(out.read_text())
        return cache[config]

    return run

"""The examples of docs/python.md run as written (from the repository root, headless)."""

import os
import re

import pytest

from conftest import ROOT


def examples():
    text = (ROOT / "docs" / "python.md").read_text()
    return re.findall(r"```python\n(.*?)```", text, flags=re.S)


def test_the_docs_have_three_examples():
    ex = examples()
    assert len(ex) == 3
    assert "LinearPhs(J, R, " in ex[0] and "simulate(plant, ctl" in ex[0]
    assert "configs/pendulum.toml" in ex[1] and "configs/timoshenko.toml" in ex[2]
    # "a 20-line example": the chain example, without blank lines.
    assert len([l for l in ex[0].splitlines() if l.strip()]) <= 20


@pytest.mark.parametrize("index, figure", [(0, "chain.png"), (1, "pendulum.png"), (2, "beam.png")])
def test_docs_example_runs(index, figure, tmp_path, monkeypatch, capsys):
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    monkeypatch.chdir(ROOT)
    code = examples()[index].replace(f'savefig("{figure}")', f'savefig({str(tmp_path / figure)!r})')
    exec(compile(code, f"docs/python.md example {index + 1}", "exec"), {"__name__": "__docs__"})
    assert (tmp_path / figure).stat().st_size > 1000
    out = capsys.readouterr().out
    assert "True" in out  # the certificates passed
    import matplotlib.pyplot as plt

    plt.close("all")

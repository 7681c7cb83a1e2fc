"""The section-4 study: report, Fig. 3 and the verdict on the paper's f^(-4/3)."""

from __future__ import annotations

import json

import pytest

from runtime.cli import main as runtime_main


@pytest.mark.slow
def test_spectrum_study(tmp_path, runslow):
    """Shortened in the default suite (6 runs, one mu); --runslow runs the paper's three mu with 100 runs each."""
    from runtime.granular.validate import study

    runs, mus = (100, (1 / 64, -1 / 64, -1.0)) if runslow else (6, (1 / 64,))
    report_path = study("granular_paper", runs=runs, mus=mus, out=tmp_path / "val", n_boot=100)
    report = report_path.read_text()
    for fig in ("fig3.png", "spectra.png"):
        assert (tmp_path / "val" / fig).stat().st_size > 10_000 and fig in report
    rows = json.loads((tmp_path / "val" / "exponents.json").read_text())
    paper = [r for r in rows if r["observable"] == "rho" and r["estimator"] == "paper" and r["f_range"] == [10, 1000]]
    assert len(paper) == len(mus) + 1  # and the conserving-noise case
    for r in paper:  # the paper's observable and estimator: about f^-2, not f^(-4/3), with either noise
        assert 1.8 < r["alpha"] < 2.2
        assert not (r["ci_low"] <= 4 / 3 <= r["ci_high"])
    assert "The paper's observable and estimator" in report
    assert len(list((tmp_path / "val").glob("ensemble_mu*.npz"))) == len(mus) + 1
    meta = json.loads((tmp_path / "val" / "validation.json").read_text())
    assert meta["model"] == "granular_paper" and meta["runs"] == runs and len(meta["ensembles"]) == len(mus) + 1


def test_spectrum_command(tmp_path, capsys):
    out = tmp_path / "ens.npz"
    assert runtime_main(["spectrum", "granular_paper", "--runs", "3", "--seed", "4",
                         "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "rho [paper] f = 10..1000" in text and out.exists()
    assert runtime_main(["spectrum", "granular_paper", "--runs", "3", "--N", "2", "--out", str(tmp_path / "x.npz")]) == 2
    assert "N = 2" in capsys.readouterr().err
    assert not (tmp_path / "x.npz").exists()

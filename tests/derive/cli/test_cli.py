"""The command line: writing and --check (drift), for both families."""

from __future__ import annotations

import shutil

from derive.cli import main
from tests.conftest import ROOT


def test_check_reports_no_drift_for_the_checked_in_module(capsys):
    assert main([str(ROOT / "models" / "gov_paper.py"), "--out", str(ROOT / "generated"), "--check"]) == 0
    assert "no drift" in capsys.readouterr().out


def test_check_reports_drift_and_writes_nothing(tmp_path, capsys):
    shutil.copy(ROOT / "generated" / "ov_bando.py", tmp_path / "ov_bando.py")
    text = (tmp_path / "ov_bando.py").read_text()
    (tmp_path / "ov_bando.py").write_text(text.replace("GAMMA_STAR = ", "GAMMA_STAR = 1 + "))
    before = (tmp_path / "ov_bando.py").read_text()
    assert main([str(ROOT / "models" / "ov_bando.py"), "--out", str(tmp_path), "--check"]) == 1
    assert "GAMMA_STAR" in capsys.readouterr().out
    assert (tmp_path / "ov_bando.py").read_text() == before
    assert not (tmp_path / "ov_bando.md").exists()


def test_writes_module_and_report(tmp_path, capsys):
    assert main([str(ROOT / "models" / "ov_bando.py"), "--out", str(tmp_path)]) == 0
    assert (tmp_path / "ov_bando.py").exists() and (tmp_path / "ov_bando.md").exists()
    assert "gamma* = 0.833333" in capsys.readouterr().out


def test_minimal_granular_model_derives(tmp_path, capsys):
    """The minimal granular file of DESIGN.md (its own symbol r) derives, and --check then finds no drift."""
    model = tmp_path / "gran.py"
    model.write_text("from sympy import symbols, tanh, sech\nr = symbols('r')\n"
                     "U = tanh(r - 2) + tanh(2)\nphi = sech(r)**2\nzeta = 2\n")
    out = tmp_path / "generated"
    assert main([str(model), "--out", str(out)]) == 0
    assert "T_c = 3.957981" in capsys.readouterr().out
    assert (out / "gran.py").exists() and (out / "gran.md").exists()
    assert main([str(model), "--out", str(out), "--check"]) == 0


def test_refuses_to_overwrite_its_own_model_file(tmp_path, capsys):
    model = tmp_path / "gran.py"
    text = "from sympy import symbols, tanh, sech\nr = symbols('r')\nU = tanh(r - 2) + tanh(2)\nphi = sech(r)**2\nzeta = 2\n"
    model.write_text(text)
    assert main([str(model), "--out", str(tmp_path)]) == 2
    assert "would overwrite the model file" in capsys.readouterr().err
    assert model.read_text() == text

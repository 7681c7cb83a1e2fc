"""Bad model files: a one-line error naming file, function and condition; exit 2; nothing written."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import pytest

from derive.cli import main
from tests.support.refusals import assert_refused_and_nothing_written, previous_module

HEAD = "from sympy import symbols, tanh, exp, Integer, I\nh = symbols('h')\n"

CASES = {
    "syntax": ("U = tanh(h - 2\n", ["syntax error", "line"]),
    "undefined": ("U = tanh(h - 2) + tanh(2)\nV = 1 + f0 * (1 - tanh(h - 2))\n", ["undefined name", "f0"]),
    "neither": ("U = tanh(h - 2) + tanh(2)\n", ["V/phi", "neither"]),
    "u_decreasing": ("U = 3 - tanh(h - 2)\nV = Integer(1)\n", ["U is not increasing"]),
    "v_increasing": ("U = tanh(h - 2) + tanh(2)\nV = 1 + tanh(h - 2) / 10\n", ["V is increasing"]),
    "no_root": ("U = 1 - exp(-h)\nV = Integer(1)\n", ["no critical point", "(UV)''"]),
    "ambiguous": ("U = tanh(h - 2) + tanh(h - 6) + 2\nV = Integer(1)\n", ["several roots", "h_c_bracket"]),
    "hirota": ("U = tanh(h - 2) - 10\nV = 3 - tanh(h - 2)\n", ["D_h", "is not > 0"]),
    "degenerate": ("U = h + (h - 2)**5 / 100\nV = Integer(1)\n", ["(UV)''' = 0"]),
    "complex": ("U = tanh(h - 2) + I\nV = Integer(1)\n", ["U", "complex constants"]),
    "other_symbol": ("k = symbols('k')\nU = tanh(h - k)\nV = Integer(1)\n", ["depends on k", "headway h only"]),
    "granular_no_zeta": ("U = tanh(h - 2) + tanh(2)\nphi = exp(-h)\n", ["zeta", "not defined"]),
    "granular_bad_zeta": ("U = tanh(h - 2) + tanh(2)\nphi = exp(-h)\nzeta = -1\n", ["zeta", "must be positive"]),
    "granular_concave": ("U = tanh(h - 2) + tanh(2)\nphi = -exp(-h)\nzeta = 2\n", ["phi''", "is not > 0"]),
    "granular_u_decreasing": ("U = 3 - tanh(h - 2)\nphi = exp(-h)\nzeta = 2\n", ["c0 = U'", "is not > 0"]),
    "granular_no_root": ("U = 1 - exp(-h)\nphi = exp(-h)\nzeta = 2\n", ["no critical point", "U''"]),
    "bad_name": ("U = tanh(h - 2) + tanh(2)\nV = Integer(1)\nname = 'not valid'\n", ["name", "identifier"]),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_model_is_rejected_cleanly(tmp_path, capsys, case):
    body, expected = CASES[case]
    assert_refused_and_nothing_written(main, tmp_path, capsys, case, HEAD + body, expected)


def test_missing_file(tmp_path, capsys):
    assert main([str(tmp_path / "nope.py"), "--out", str(tmp_path)]) == 2
    assert "cannot read the model file" in capsys.readouterr().err


def test_exit_status_and_no_traceback_in_a_real_process(tmp_path):
    model = tmp_path / "bad.py"
    model.write_text(HEAD + "U = 1 - exp(-h)\nV = Integer(1)\n")
    proc = subprocess.run([sys.executable, "-m", "derive", str(model), "--out", str(tmp_path / "g")],
                          capture_output=True, text=True)
    assert proc.returncode == 2
    assert "Traceback" not in proc.stderr and "no critical point" in proc.stderr
    assert not (tmp_path / "g").exists()


def test_failed_verification_leaves_the_old_module(tmp_path, capsys, monkeypatch):
    from derive import traffic
    from derive.errors import VerificationError

    def fail(der):
        raise VerificationError(f"{der.model.source}: independent checks failed: forced")

    monkeypatch.setattr(traffic, "verify", fail)
    model = tmp_path / "ov.py"
    model.write_text(textwrap.dedent(HEAD + "U = tanh(h - 2) + tanh(2)\nV = Integer(1)\n"))
    out = tmp_path / "generated"
    out.mkdir()
    (out / "ov.py").write_text(previous_module("ov"))
    assert main([str(model), "--out", str(out)]) == 3
    assert (out / "ov.py").read_text() == previous_module("ov")
    assert not (out / "ov.md").exists()


def test_one_failing_model_of_several_writes_nothing(tmp_path, capsys):
    """derive A.py B.py: B refused while it is derived (its uniform flow does not relax) leaves A unwritten too (A's
    files were written before the failure: the docs say nothing is written unless every derivation succeeds)."""
    law = ("from sympy import symbols, tanh\nh, v = symbols('h v', real=True)\na = symbols('a', positive=True)\n"
           "parameters = {a: 1.5}\ncontrol = a\n")
    good, bad = tmp_path / "good.py", tmp_path / "bad.py"
    good.write_text(law + "F = a * (tanh(h - 2) + tanh(2) - v)\n")
    bad.write_text(law + "F = a * (v - tanh(h - 2) - tanh(2))\n")
    out = tmp_path / "generated"
    assert main([str(good), str(bad), "--out", str(out)]) == 2
    assert "F_v = dF/dv = 1.5 > 0" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())

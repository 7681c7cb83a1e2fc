"""Decimals in a model file mean the decimals typed (derive/model.py, README "Decimals"): the literals are read as
exact rationals before the file runs, floats made while it runs as the simpler of their shortest decimal and a
small fraction, and every conversion is recorded for the report."""

from __future__ import annotations

import numpy as np
import sympy as sp

from derive.model import H, exact_rational, load_model


def _load(tmp_path, text: str, name: str = "m"):
    path = tmp_path / f"{name}.py"
    path.write_text(text, encoding="utf-8")
    return load_model(path)


def test_typed_decimals_are_the_exact_rationals(tmp_path):
    model = _load(tmp_path, "from sympy import symbols, tanh\nh = symbols('h', real=True)\n"
                            "U = 6.75 + 7.91*tanh(0.13*(h - 5.0) - 1.57)\nV = 1\n")
    expected = sp.Rational(675, 100) + sp.Rational(791, 100) * sp.tanh(sp.Rational(13, 100) * (H - 5) - sp.Rational(157, 100))
    assert sp.simplify(model.functions["U"] - expected) == 0
    assert not model.functions["U"].atoms(sp.Float)
    recorded = {c.literal: c.value for c in model.conversions}
    assert recorded["0.13"] == sp.Rational(13, 100) and recorded["1.57"] == sp.Rational(157, 100)
    assert recorded["5.0"] == 5  # written as a decimal, so listed


def test_floats_made_while_the_file_runs(tmp_path):
    model = _load(tmp_path, "import numpy as np\nfrom sympy import symbols, tanh\nh = symbols('h', real=True)\n"
                            "f0 = 3/5\nc = 1/3\nU = tanh(h - 2) + np.float64(0.1)\nV = 1 + f0*(1 - tanh(h - 2)) + c*0\n")
    u, v = model.functions["U"], model.functions["V"]
    assert sp.simplify(u - (sp.tanh(H - 2) + sp.Rational(1, 10))) == 0
    assert sp.simplify(v - (1 + sp.Rational(3, 5) * (1 - sp.tanh(H - 2)))) == 0
    assert exact_rational(sp.Float(1 / 3)) == sp.Rational(1, 3)  # the small fraction, not 3333333333333333/10^16
    assert exact_rational(sp.Float(0.6)) == sp.Rational(3, 5)  # the shortest decimal
    assert exact_rational(sp.Float(np.pi)) == sp.Rational(repr(np.pi))  # neither simpler: the decimal of the double
    assert exact_rational(sp.Float("0.13", 30)) == sp.Rational(13, 100)  # more digits than a double: its own

"""Issue 8: `python -m runtime validate NAME --quick` settles for user models in any units.

Each model of the corpus is derived, then validated quickly (eps = 1/2 and 1/4 rings); every
time-stepped run must reach its steady state (co-moving distance to the exact travelling wave
below 1e-5 of eps A at two snapshots): six models, among them the rational OV function, whose
h_c = 0.577 is smaller than the paper's initial amplitude, and Helbing and Tilch's SI-unit
function, where the paper's kick grew two jams. Every user-model file is of the second tier
(tests/tiers.py); the default tier validates the shipped models (tests/runtime/traffic/test_validate.py).
"""

from __future__ import annotations

import json

import pytest

from derive.cli import main as derive_main
from runtime.cli import main as runtime_main

from .test_user_models import CORPUS

DEFAULT = ("rational_hill2.py", "helbing_tilch1998.py")
MORE = ("bando1995_si_units.py", "piecewise_smoothstep.py", "clipped_max.py", "gov_f0_decimal.py")


@pytest.mark.full
@pytest.mark.parametrize("position", range(len(DEFAULT)))
def test_quick_validation_reaches_steady_states(position, tmp_path):
    """Model `position` of DEFAULT, then those of MORE at the same position."""
    names = [DEFAULT[position], *MORE[position::len(DEFAULT)]]
    for name in names:
        _validate_quickly(name, tmp_path / name.removesuffix(".py"))


def _validate_quickly(name, tmp_path):
    assert derive_main([str(CORPUS / name), "--out", str(tmp_path / "gen")]) == 0
    module = next((tmp_path / "gen").glob("*.py"))
    assert runtime_main(["validate", str(module), "--quick", "--out", str(tmp_path / "val")]) == 0
    record = json.loads((tmp_path / "val" / "validation.json").read_text())
    assert record["runs"] and not record["skipped"]
    for run in record["runs"]:
        assert run["converged"], (name, run)
        assert run["init"] == "paper"  # the model-scaled kink pair, not the paper's 18.7/N

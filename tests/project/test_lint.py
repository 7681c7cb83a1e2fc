"""ruff on the hand-written code (the project's rule set, pyproject.toml) and on the code the pipeline writes: the
checked-in generated modules (the steppers rendered for every shipped model are linted by tests/runtime/core/test_contract.py
and tests/runtime/core/test_parameters.py with the same rules).

The written code is held to pyflakes' rules (F: undefined or unused names, repeated keys, redefinitions) and E9
(syntax errors): what signals a real defect in generated text. Style rules (line length, import order, ...) are left
out there: the printer's line breaking and the templates' import layout are not meant to meet them.
"""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import GRANULAR_MODELS, MODELS, ROOT

WRITTEN_RULES = "F,E9"


def _ruff(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", *args], cwd=ROOT, capture_output=True,
                          text=True, check=False)


def test_ruff_is_installed():
    out = subprocess.run([sys.executable, "-m", "ruff", "--version"], capture_output=True, text=True, check=False)
    assert out.returncode == 0, "ruff is missing: pip install -e '.[test]'"


def test_hand_written_code_is_ruff_clean():
    out = _ruff(".")
    assert out.returncode == 0, out.stdout + out.stderr


def test_generated_modules_pass_pyflakes():
    files = sorted(str(p) for p in (ROOT / "generated").glob("*.py"))
    assert len(files) >= len(MODELS) + len(GRANULAR_MODELS)  # every checked-in module, the shipped ones at least
    out = _ruff("--isolated", "--select", WRITTEN_RULES, *files)
    assert out.returncode == 0, out.stdout + out.stderr

"""The README documents the exit codes of both command lines, and its user scripts that import a generated module
run in a copy of the project."""

from __future__ import annotations

import re

import pytest

from tests.cli.commands import ROOT

pytestmark = pytest.mark.slow  # main(argv) in the default tier, real processes in the second (tests/cli/commands.py)


def test_readme_documents_the_exit_codes():
    """Issue 9: "Exit codes documented in the README and consistent across both CLIs: 0 success, 1 drift (derive
    --check), 2 unusable input, 3 failed independent check, 130 interrupted.\""""
    text = (ROOT / "README.md").read_text()
    for pattern in (r"\b0\b[^.]{0,40}success", r"\b1\b[^.]{0,40}drift", r"\b2\b[^.]{0,40}(unusable|bad input)",
                    r"\b3\b[^.]{0,40}independent check", r"\b130\b[^.]{0,40}interrupt"):
        assert re.search(pattern, text, re.I), f"README: no exit code matching {pattern!r}"
    assert "python -m runtime" in text and "python -m derive" in text


def test_readme_shows_a_user_script_that_imports_a_generated_module(run, proj):
    """Issue 9: "the README must show how a user's own script uses one" -- every python block of the README that
    imports a generated module runs in a copy of the project."""
    blocks = re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    scripts = [b for b in blocks if re.search(r"^\s*(import generated\.|from generated|.*load_generated)", b, re.M)]
    assert scripts, "the README shows no script that imports a generated module"
    for script in scripts:
        r = run(["-c", script], proj)
        assert r.returncode == 0, r.describe()

"""The README's quick start and CI agree: `.ci/run` runs exactly the README's test command (the second command
of "Quick start", the default tier) as one of its lines, then the second tier (tests/tiers.py), before it builds the
documentation, and the first command derives, checks and validates the paper's two models."""

from __future__ import annotations

import re

from tests.conftest import ROOT


def _quick_start_commands() -> list[str]:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    section = text.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    return [block.strip() for block in re.findall(r"```bash\n(.*?)```", section, re.S)]


def test_ci_runs_the_readmes_test_command():
    commands = _quick_start_commands()
    assert len(commands) == 2, commands
    ci_lines = [line for line in (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
                if line.strip() and not line.startswith("#")]
    assert commands[1] in ci_lines, f".ci/run does not run the README's test command {commands[1]!r}: its lines are {ci_lines}"
    second = [i for i, line in enumerate(ci_lines) if line.startswith("python -m pytest --full")]
    assert second and min(second) > ci_lines.index(commands[1]), f".ci/run runs the second tier after the first: {ci_lines}"
    docs = [i for i, line in enumerate(ci_lines) if line.startswith("python -m sphinx ")]
    assert docs and min(docs) > max(second), ".ci/run builds the documentation after the tests"


def test_main_job_derives_checks_and_validates_both_paper_models():
    main_job = _quick_start_commands()[0]
    for step in ("python -m derive models/gov_paper.py models/granular_paper.py", "python -m derive models/*.py --check",
                 "python -m runtime validate gov_paper", "python -m runtime validate granular_paper"):
        assert step in main_job, step

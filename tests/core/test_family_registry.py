"""The runtime's family registry (runtime.families): each family declares the commands that take its
models and its validation's own options; an entry point given a model of another family, or an option
that family has not, refuses it in one line (exit 2) before anything is computed, naming what would work."""

from __future__ import annotations

import pytest

from runtime import validate
from runtime.cli import main
from runtime.core.errors import UsageError
from runtime.families import REGISTRY, entry_of, missing_names, require, validate_options
from tests.conftest import ROOT, load_generated

TRAFFIC = load_generated("gov_paper")
GRANULAR = load_generated("granular_paper")
T, G = str(ROOT / "generated" / "gov_paper.py"), str(ROOT / "generated" / "granular_paper.py")


@pytest.mark.parametrize(("argv", "expected"), [
    (["spectrum", T, "--out", "s.npz"], "not a granular model"),
    (["sweep", G, "--out", "sweep"], "not a traffic model"),
    (["phase-diagram", G, "--out", "phase"], "not a traffic model"),
    (["validate", T, "--runs", "3", "--out", "v"], "takes no --runs"),
    (["validate", T, "--workers", "2", "--out", "v"], "takes no --workers"),
])
def test_a_command_refuses_a_model_or_option_of_another_family(argv, expected, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and "\n" not in err
    assert list(tmp_path.iterdir()) == []  # refused before anything was written


def test_a_refusal_names_the_commands_that_run_the_model():
    with pytest.raises(UsageError) as err:
        require(TRAFFIC, "spectrum")
    assert all(f"python -m runtime {c} gov_paper" in str(err.value) for c in entry_of(TRAFFIC).commands)
    assert require(GRANULAR, "spectrum") is REGISTRY["granular"]


def test_validation_options_belong_to_their_family():
    assert validate_options(GRANULAR, {"runs": 3, "workers": None, "scheduler": None}) == {"runs": 3}
    assert validate_options(TRAFFIC, {"runs": None}) == {}
    with pytest.raises(UsageError, match="takes no --scheduler"):
        validate(TRAFFIC, scheduler="tcp://nowhere:8786")
    with pytest.raises(UsageError, match="takes no --seed"):  # an option no family has
        validate_options(GRANULAR, {"seed": 1})


def test_a_flag_of_the_module_adds_the_names_it_promises():
    entry = entry_of(GRANULAR)
    assert set(entry.flagged["SHARED_TANH"]) <= set(entry.required_names(GRANULAR)) or not GRANULAR.SHARED_TANH
    assert missing_names(GRANULAR) == [] and missing_names(TRAFFIC) == []


def _family_name_comparisons(path, names):
    """(line, text) of every comparison or match case in a source file that tests a value against a family name."""
    import ast

    tree = ast.parse(path.read_text(), str(path))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Compare):
            operands = [node.left, *node.comparators]
        elif isinstance(node, ast.match_case):
            operands = [getattr(node.pattern, "value", None)]
        else:
            continue
        for op in operands:
            values = op.elts if isinstance(op, ast.Tuple | ast.List | ast.Set) else [op]
            if any(isinstance(v, ast.Constant) and v.value in names for v in values):
                found.append((node.lineno, ast.unparse(node) if isinstance(node, ast.Compare) else "case"))
    return found


def test_no_code_outside_the_registries_compares_a_familys_name():
    from pathlib import Path

    import derive.families
    import runtime.families

    root = Path(__file__).resolve().parents[2]
    names = set(derive.families.REGISTRY) | set(runtime.families.REGISTRY)
    registries = {root / "derive" / "families.py", root / "runtime" / "families.py"}
    offenders = {str(p.relative_to(root)): hits for package in ("derive", "runtime", "hn_errors")
                 for p in sorted((root / package).rglob("*.py")) if p not in registries
                 if (hits := _family_name_comparisons(p, names))}
    assert not offenders, offenders


def test_the_family_name_scan_finds_a_comparison(tmp_path):
    source = tmp_path / "branchy.py"
    source.write_text('def f(mod):\n    if mod.MODEL["family"] == "granular":\n        return 1\n'
                      '    return 2 if kind in ("traffic", "x") else 3\n')
    assert [line for line, _ in _family_name_comparisons(source, {"traffic", "granular"})] == [2, 4]

"""Family differences live in the registries (derive/families.py, runtime/families.py): no other code compares a
value with a family's name."""

from __future__ import annotations

import ast

import derive.families
import runtime.families
from tests.conftest import ROOT


def _family_name_comparisons(path, names):
    """(line, text) of every comparison or match case in a source file that tests a value against a family name."""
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
    root = ROOT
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

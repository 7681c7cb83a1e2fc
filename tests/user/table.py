"""Table of the issue-8 corpus against today's derive: ``python -m tests.user.table [--json FILE]``.

For every file in tests/user/models/: the expected outcome, what ``python -m derive FILE`` does
now (exit status and first line of stderr, or of stdout on success), the oracle's h_c, a_c or
T_c and gamma*, whether the generated constants agree with the oracle (RTOL of the test
suite) and the time derive took. Run from the repository root.
"""

from __future__ import annotations

import argparse
import json
import tempfile
from pathlib import Path

import mpmath

from . import oracle
from .test_user_models import FILES, compare, expectation, module_values, run_derive


def _oracle_cells(path: Path) -> tuple[list[str], dict | None]:
    try:
        v = oracle.constants(path)
    except oracle.OracleRefusal as exc:
        return [f"refuse ({exc.reason})", "", ""], None
    if "A_C" in v:
        return [mpmath.nstr(v["H_C"], 12), "a_c " + mpmath.nstr(v["A_C"], 12), mpmath.nstr(v["GAMMA_STAR"], 12)], v
    return [mpmath.nstr(v["H_C"], 12), "T_c " + mpmath.nstr(v["T_C"], 12), ""], v


def _agreement(run, values: dict | None) -> str:
    if run.status != 0 or values is None:
        return ""
    doubles, _ = module_values(run)
    rows = compare(doubles, values)
    missing = [key for key, got, _, _ in rows if got is None]
    if missing:
        return "missing " + ", ".join(missing)
    rel = {key: float(abs(mpmath.mpf(got) - want) / abs(want)) for key, got, want, _ in rows if want != 0 and key != "BETA"}
    worst = max(rel, key=rel.get)
    bad = [key for key, *_, ok in rows if not ok]
    return f"{'DIFFERS: ' + ', '.join(bad) if bad else 'ok'} (max rel {rel[worst]:.1e} at {worst})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", type=Path, help="also write the rows as JSON")
    args = parser.parse_args()
    rows = []
    print("| file | expected | now: exit, first line | oracle h_c | oracle a_c / T_c | oracle gamma* | vs oracle | s |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for path in FILES:
            exp = expectation(path)
            run = run_derive(path, Path(tmp) / path.stem / "out")
            text = run.stderr.strip() or run.stdout.strip()
            first = text.splitlines()[0] if text else ""
            if run.status == 1 and "Traceback" in text:
                first = f"traceback ({len(text.splitlines())} lines): {text.splitlines()[-1]}"
            first = first.replace(str(path), path.name).replace("|", "\\|")
            cells, values = _oracle_cells(path)
            agree = _agreement(run, values)
            want = "derive" if exp.derive else "refuse: " + " / ".join(exp.keywords)
            row = [path.name, want, f"{run.status}: {first[:150]}", *cells, agree, f"{run.seconds:.1f}"]
            rows.append(dict(zip(["file", "expected", "now", "h_c", "a_c_or_T_c", "gamma_star", "vs_oracle", "seconds"],
                                 row, strict=True)))
            print("| " + " | ".join(c.replace("|", "\\|") if i != 2 else c for i, c in enumerate(row)) + " |", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))


if __name__ == "__main__":
    main()

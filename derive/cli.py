"""``python -m derive MODEL.py [...]``: derive, verify and write generated modules.

Exit status: 0 success (or no drift with --check), 1 drift found by --check, 2 a model is
unusable (the message names file, function and condition), 3 an independent numerical
check failed. Nothing is written unless the whole derivation and all checks succeed.
"""

from __future__ import annotations

import argparse
import difflib
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .codegen.files import write_atomically
from .codegen.module import drift_view
from .errors import ModelError, VerificationError
from .families import family
from .model import load_model
from .parametric import fixed_name, parse_settings, verify_family


@dataclass(frozen=True)
class Rendered:
    name: str
    module: str
    report: str
    summary: str


def render(model_path: str | Path, settings: list[str] | None = None) -> Rendered:
    """Load, derive and verify a model with its family's implementation; return the texts (nothing is written).

    settings (``--set f0=0.6``) make a fixed-value model of a parametric one, under its own name."""
    model = load_model(model_path)
    if settings:
        values = parse_settings(model, settings)
        model = model.at(values, name=fixed_name(model, values))
    impl = family(model.family).implementation()
    der = impl.derive(model)
    verification = impl.verify(der)
    if getattr(der, "parametric", None) is not None:
        verification = verify_family(impl, der, verification)
    return Rendered(model.name, impl.render_module(der, verification), impl.render_report(der, verification),
                    impl.summary(der, verification))


def _drift(rendered: Rendered, out_dir: Path) -> list[str]:
    path = out_dir / f"{rendered.name}.py"
    if not path.exists():
        return [f"{path}: missing (run without --check to generate it)"]
    old, new = drift_view(path.read_text(encoding="utf-8")), drift_view(rendered.module)
    if old == new:
        return []
    diff = difflib.unified_diff(old.splitlines(), new.splitlines(), f"{path} (on disk)", f"{path} (fresh)", lineterm="", n=0)
    return [f"{path}: differs from a fresh derivation:", *list(diff)[:40]]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m derive", description=__doc__.split("\n\n")[0],
                                     epilog="Model files are executed as Python: use only your own.")
    parser.add_argument("models", nargs="+", help="model files (e.g. models/gov_paper.py)")
    parser.add_argument("--out", default="generated", type=Path, help="output directory (default: ./generated)")
    parser.add_argument("--check", action="store_true", help="report drift between a fresh derivation and the files on disk; write nothing")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="a parametric model at fixed values (a module of its own, verified like any model)")
    args = parser.parse_args(argv)

    status = 0
    for path in args.models:
        start = time.perf_counter()
        try:
            rendered = render(path, args.set)
        except ModelError as exc:
            print(f"derive: error: {exc}", file=sys.stderr)
            return 2
        except VerificationError as exc:
            print(f"derive: verification failed: {exc}", file=sys.stderr)
            return 3
        elapsed = time.perf_counter() - start
        if args.check:
            problems = _drift(rendered, args.out)
            if problems:
                print("\n".join(problems))
                status = 1
            else:
                print(f"{path}: no drift ({args.out / rendered.name}.py matches a fresh derivation, {elapsed:.1f} s)")
            continue
        module_path, report_path = args.out / f"{rendered.name}.py", args.out / f"{rendered.name}.md"
        if Path(path).resolve() in (module_path.resolve(), report_path.resolve()):
            print(f"derive: error: {path}: writing {module_path} would overwrite the model file; choose another --out",
                  file=sys.stderr)
            return 2
        write_atomically({module_path: rendered.module, report_path: rendered.report})
        print(f"{path} -> {module_path}, {report_path} ({elapsed:.1f} s)\n  {rendered.summary}")
    return status

"""``python -m derive MODEL.py [...]``: derive, verify and write generated modules.

Exit status (the same codes as ``python -m runtime``): 0 success (or no drift with --check),
1 drift found by --check, 2 unusable input (a model, an output path; one line naming the file,
the function and the condition), 3 an independent numerical check failed, 130 interrupted
(SIGINT or SIGTERM), 70 an internal error (rerun with --debug for the traceback). Nothing is
written unless the whole derivation and all checks succeed.

The independent parts of the work (several models, a family's range ends, the checks of one
model) run on the machine's cores in forked worker processes; DERIVE_WORKERS=1 keeps everything
in one process, DERIVE_WORKERS=K allows K.

Before anything is derived, every model file is loaded and every output is checked: two models
with one name, an --out that is a file, and a target that is not a generated module of the same
model file (another model's module, a model file, a file of the user's) are refused unless
--force.
"""

from __future__ import annotations

import argparse
import difflib
import re
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from functools import partial
from pathlib import Path
from typing import TYPE_CHECKING

from hn_errors import EXIT_DRIFT, EXIT_INTERNAL, EXIT_INTERRUPTED, EXIT_OK, EXIT_USAGE, HNError

from .errors import UsageError

if TYPE_CHECKING:
    from .model import Model

# sympy, mpmath and numpy are imported by the functions that use them, not here: `python -m derive --help`
# (and a refused argument) answers without them (tests/cli/test_cli_imports.py; benchmarks/bench_cli.py)

PROG = "python -m derive"


@dataclass(frozen=True)
class Rendered:
    """The texts of one derived and verified model, as :func:`render` returns them (nothing written).

    Parameters
    ----------
    name : str
        The model's name (the stem of ``NAME.py`` and ``NAME.md``).
    module : str
        The generated module ``generated/NAME.py``.
    report : str
        The derivation report ``generated/NAME.md``.
    summary : str
        One line for the command line (the main constants and the number of checks passed).
    """

    name: str
    module: str
    report: str
    summary: str


def render(model: str | Path | Model, out_dir: str | Path | None = None) -> Rendered:
    """Load (unless given a Model), derive and verify a model with its family's implementation; return the
    texts (nothing is written). With out_dir the recorded model path is relative to its project root.

    Parameters
    ----------
    model : str, Path or Model
        A model file (loaded with :func:`~derive.model.load_model`) or a loaded model.
    out_dir : str or Path, optional
        The folder the outputs are meant for; the model path they record is made relative to its
        project root (the parent of out_dir).

    Returns
    -------
    Rendered
        The module, the report and the summary line.

    Raises
    ------
    ModelError
        An unusable model.
    VerificationError
        An independent check failed.
    """
    from .codegen.files import project_root, source_label
    from .codegen.module import replace_verification
    from .core.timing import phase
    from .families import family
    from .model import Model, load_model
    from .parametric import verify_family

    if not isinstance(model, Model):
        with phase("model load"):
            model = load_model(model)
    if out_dir is not None:
        model = replace(model, label=source_label(model.source, project_root(out_dir)))
    impl = family(model.family).implementation()
    with phase("derive"):
        der = impl.derive(model)
    with phase("verify"):
        verification = impl.verify(der)
    checked = None
    if getattr(der, "parametric", None) is not None:  # a family: checked again at the ends of its ranges
        with phase("verify the family at its range ends"):
            verification, checked = verify_family(impl, der, verification)
    with phase("render module"):  # a family's module is the checked one with the whole record
        module = impl.render_module(der, verification) if checked is None else replace_verification(checked, verification)
    with phase("render report"):
        report = impl.render_report(der, verification)
    return Rendered(model.name, module, report, impl.summary(der, verification))


def _drift(rendered: Rendered, out_dir: Path) -> list[str]:
    from .codegen.module import drift_view

    path = out_dir / f"{rendered.name}.py"
    if not path.exists():
        return [f"{path}: missing (run without --check to generate it)"]
    old, new = drift_view(path.read_text(encoding="utf-8")), drift_view(rendered.module)
    if old == new:
        return []
    diff = difflib.unified_diff(old.splitlines(), new.splitlines(), f"{path} (on disk)", f"{path} (fresh)", lineterm="", n=0)
    return [f"{path}: differs from a fresh derivation:", *list(diff)[:40]]


# ---------------------------------------------------------------------------------------------
# the output guard (the same rules as runtime/core/outputs.py, for derive's own files)

_MODULE_SOURCE = re.compile(r"\A# GENERATED by `python -m derive [^\n]*\n# source model: ([^\n]+)\n")
_REPORT_SOURCE = re.compile(r"\A# Derivation report: [^\n]*\n\nGenerated by `python -m derive [^`]*` from `([^`]+)`")


def _recorded_source(path: Path, pattern: re.Pattern) -> str | None:
    """The model path a generated module or report records, or None if the file is not one."""
    try:
        with path.open("r", encoding="utf-8", errors="replace") as fh:
            head = fh.read(4096)
    except OSError:
        return None
    match = pattern.match(head)
    return match.group(1).strip() if match else None


def _check_targets(models: list[Model], out_dir: Path, force: bool) -> None:
    """Refuse (UsageError) outputs that would replace files of another model or of the user."""
    from .codegen.files import project_root

    root = project_root(out_dir)
    for m in models:
        own = Path(m.source).resolve()
        for path, pattern in ((out_dir / f"{m.name}.py", _MODULE_SOURCE), (out_dir / f"{m.name}.md", _REPORT_SOURCE)):
            if path.resolve() == own:
                raise UsageError(f"{m.source}: writing {path} would overwrite the model file; choose another --out")
            if force or not path.exists():
                continue
            if path.is_dir():
                raise UsageError(f"{m.source}: {path} is a folder; choose another --out or another name")
            recorded = _recorded_source(path, pattern)
            if recorded is None:
                raise UsageError(f"{m.source}: {path} exists and is not a file derive wrote (a model file? your own?); "
                                 f"refusing to overwrite it: choose another --out or name, or pass --force")
            if (root / recorded).resolve() != own:
                raise UsageError(f"{m.source}: {path} belongs to another model ({recorded}): model name {m.name!r} is "
                                 f"taken; set name = '...' in {m.source}, choose another --out, or pass --force")


def _load_all(paths: list[str], settings: list[str] | None = None) -> list[Model]:
    """Every model loaded (cheap) before anything is derived; two models with one name are refused.

    settings (``--set f0=0.6``) make each a fixed-value model of a parametric one, under its own name."""
    from .model import load_model
    from .parametric import fixed_name, parse_settings

    models = [load_model(p) for p in paths]
    if settings:
        models = [m.at(values, name=fixed_name(m, values)) for m in models for values in [parse_settings(m, settings)]]
    seen: dict[str, Model] = {}
    for m in models:
        if m.name in seen and Path(seen[m.name].source).resolve() != Path(m.source).resolve():
            raise UsageError(f"{seen[m.name].source} and {m.source} both define the model name {m.name!r}; "
                             "their outputs would overwrite each other: rename one (name = '...')")
        seen[m.name] = m
    unique = {Path(m.source).resolve(): m for m in models}
    return list(unique.values())


# ---------------------------------------------------------------------------------------------
# the command line: one error boundary, one signal handler


class _Parser(argparse.ArgumentParser):
    """argparse with its errors as one line (``derive: error: ...``) and exit 2."""

    def error(self, message: str):
        print(f"derive: error: {message} (see {self.prog} --help)", file=sys.stderr)
        sys.exit(EXIT_USAGE)


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog=PROG, description=__doc__.split("\n\n")[0],
                     epilog="Model files are executed as Python: use only your own.")
    parser.add_argument("models", nargs="+", help="model files (e.g. models/gov_paper.py)")
    parser.add_argument("--out", default="generated", type=Path, help="output directory (default: ./generated)")
    parser.add_argument("--check", action="store_true", help="report drift between a fresh derivation and the files on disk; write nothing")
    parser.add_argument("--force", action="store_true",
                        help="overwrite files in --out that derive did not write for this model file")
    parser.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                        help="a parametric model at fixed values (a module of its own name, verified like any model)")
    parser.add_argument("--debug", action="store_true", help="show the traceback of an error")
    return parser


class _Interrupted(KeyboardInterrupt):
    """SIGTERM, handled like Ctrl-C."""


@contextmanager
def _interruptible() -> Iterator[None]:
    """SIGINT raises KeyboardInterrupt and SIGTERM raises like it, so temporary files are removed (a copy
    of the idea of runtime/core/signals.py; derive does not import the runtime). SIGINT is set
    explicitly: a process started in the background by a shell without job control inherits SIGINT
    ignored, and Python then leaves it ignored (the runtime sets both, so both command lines stop alike)."""
    def on_term(signum, frame):
        raise _Interrupted("SIGTERM")

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, on_term),
                signal.SIGINT: signal.signal(signal.SIGINT, signal.default_int_handler)}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        with _interruptible():
            return _run(args)
    except KeyboardInterrupt as exc:
        name = "SIGTERM" if isinstance(exc, _Interrupted) else "SIGINT"
        print(f"derive: interrupted ({name}); nothing written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except HNError as exc:  # a ModelError or UsageError (2), a VerificationError (3): hn_errors' table
        if args.debug:
            traceback.print_exc()
        print(f"derive: {exc.label}: {exc}", file=sys.stderr)
        return exc.exit_status
    except Exception as exc:
        if args.debug:
            traceback.print_exc()
        print(f"derive: internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


def _timed_render(model: Model, out: Path) -> tuple[Rendered, float]:
    start = time.perf_counter()
    rendered = render(model, out)
    return rendered, time.perf_counter() - start


def _run(args) -> int:
    from .codegen.files import write_atomically
    from .core.parallel import fork_map, workers_available
    from .families import family

    if args.out.exists() and not args.out.is_dir():
        raise UsageError(f"--out {args.out}: is a file, not a folder")
    models = _load_all(args.models, args.set)
    if not args.check:
        _check_targets(models, args.out, args.force)
    status = EXIT_OK
    # the models are independent: derived on the cores, then compared or written in order once every one of them has
    # succeeded (the first failure is reported and nothing is written: docs/guide/derive.md)
    costs = [1 + 2 * len(m.parameter_ranges) for m in models]  # a family is derived again at its range ends
    if len(models) > 1 and workers_available() > 1:  # what every model of a family needs: once, before the fork
        for name in dict.fromkeys(m.family for m in models):
            prepare = getattr(family(name).implementation(), "prepare", None)
            if prepare is not None:
                prepare()
    outcomes = fork_map(partial(_timed_render, out=args.out), models, costs, return_exceptions=True)
    failed = next((outcome for outcome in outcomes if isinstance(outcome, Exception)), None)
    if failed is not None:
        raise failed
    for model, (rendered, elapsed) in zip(models, outcomes, strict=True):
        if args.check:
            problems = _drift(rendered, args.out)
            if problems:
                print("\n".join(problems))
                status = EXIT_DRIFT
            else:
                print(f"{model.source}: no drift ({args.out / rendered.name}.py matches a fresh derivation, {elapsed:.1f} s)")
            continue
        module_path, report_path = args.out / f"{rendered.name}.py", args.out / f"{rendered.name}.md"
        write_atomically({module_path: rendered.module, report_path: rendered.report})
        print(f"{model.source} -> {module_path}, {report_path} ({elapsed:.1f} s)\n  {rendered.summary}")
    return status

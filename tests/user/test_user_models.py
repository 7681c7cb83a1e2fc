"""Acceptance corpus of issue 8: model files written the way users and the literature write them.

Every file in tests/user/models/ states its source and its expected outcome in its first
comment lines:

* ``# expect: derive``: ``python -m derive FILE --out DIR`` exits 0 and the generated module's
  constants agree with the independent mpmath oracle (tests/user/oracle.py);
* ``# expect: refuse: KEYWORD``: exit 2, exactly one line on stderr that contains KEYWORD
  (alternatives separated by `` | ``), and nothing written;
* ``# same as: OTHER.py`` (optional): both files give identical ``CONSTANTS_30`` (a decimal
  0.6 and Rational(3, 5) are the same model).

Tolerance of the comparison with the oracle: the derivation carries 40 digits and emits
doubles, the oracle carries 40 digits as well, so a correct module agrees to the rounding
of a double (~1e-16 relative); the test allows RTOL = 1e-12, which leaves room for a
condition number up to 1e4 and still catches any formula or semantics error above that.

Each model is derived once per test module, through the command line's entry point
(derive.cli.main) in the test process, so the model-independent derivation is shared.

Tiers (tests/tiers.py): the default tier runs the files of ``DEFAULT_TIER`` (a traffic model and its decimal twin,
a clipped one, a granular one, two refusals: one before and one after the derivation); the second tier (``--full``)
every other file of the corpus.
"""

from __future__ import annotations

import ast
import contextlib
import io
import re
import time
from dataclasses import dataclass
from pathlib import Path

import mpmath
import pytest

from tests.tiers import first_in_default

from . import oracle

ROOT = Path(__file__).resolve().parents[2]
CORPUS = Path(__file__).resolve().parent / "models"
FILES = sorted(CORPUS.glob("*.py"))
RTOL = 1e-12
BETA_ATOL = 1e-12  # beta is 0 for every V = 1 model: compared absolutely as well
TRAFFIC_KEYS = ("H_C", "A_C", "C0", "BETA", "GAMMA_PLUS", "GAMMA_MINUS", "GAMMA_STAR", "AMPLITUDE")
GRANULAR_KEYS = ("H_C", "T_C", "C0", "PHI2")
DEFAULT_TIER = frozenset({"gov_f0_rational.py", "gov_f0_decimal.py", "clipped_max.py", "granular_zeta_half.py",
                          "complex_constant.py", "kink_at_hc_max.py"})


_EXPECT = re.compile(r"^# expect: (?:(?P<derive>derive)|refuse: (?P<keywords>.+?))\s*$", re.M)
_SAME = re.compile(r"^# same as: (?P<other>\S+)\s*$", re.M)


@dataclass(frozen=True)
class Expectation:
    derive: bool
    keywords: tuple[str, ...]  # any one of them must appear in the refusal line
    same_as: Path | None


@dataclass
class Run:
    status: int
    stdout: str
    stderr: str
    out: Path
    seconds: float

    def written(self) -> list[Path]:
        return sorted(self.out.iterdir()) if self.out.exists() else []


def expectation(path: Path) -> Expectation:
    """The expected outcome stated in a corpus file's leading comment."""
    head = path.read_text().split("\n\n")[0]
    m = _EXPECT.search(head)
    if m is None:
        raise ValueError(f"{path.name}: no '# expect:' line in the leading comment")
    same = _SAME.search(head)
    return Expectation(
        derive=bool(m["derive"]),
        keywords=tuple(k.strip() for k in m["keywords"].split(" | ")) if m["keywords"] else (),
        same_as=(path.parent / same["other"]).resolve() if same else None,
    )


def run_derive(path: Path, out: Path) -> Run:
    """``python -m derive PATH --out OUT``, through the command line's own entry point in this process (the
    model-independent derivation is then derived once, not once per file; the exit status and the two
    streams are those of the command)."""
    from derive.cli import main

    stdout, stderr = io.StringIO(), io.StringIO()
    start = time.perf_counter()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        status = main([str(path), "--out", str(out)])
    return Run(status, stdout.getvalue(), stderr.getvalue(), out, time.perf_counter() - start)


def module_values(run: Run) -> tuple[dict[str, float], dict[str, str]]:
    """(top-level float constants, CONSTANTS_30) of the one generated module, read with ast."""
    modules = [p for p in run.written() if p.suffix == ".py"]
    assert len(modules) == 1, f"expected one generated module in {run.out}, found {[p.name for p in modules]}"
    doubles: dict[str, float] = {}
    strings: dict[str, str] = {}
    for node in ast.parse(modules[0].read_text()).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            name = node.targets[0].id
            if name == "CONSTANTS_30":
                strings = ast.literal_eval(node.value)
            elif isinstance(node.value, ast.Constant | ast.UnaryOp) and name.isupper():
                try:
                    value = ast.literal_eval(node.value)
                except ValueError:
                    continue
                if isinstance(value, int | float) and not isinstance(value, bool):
                    doubles[name] = float(value)
    return doubles, strings


def compare(doubles: dict[str, float], values: dict) -> list[tuple[str, float | None, mpmath.mpf, bool]]:
    """(key, module double, oracle value, within tolerance) for the keys of the model's family."""
    keys = TRAFFIC_KEYS if "A_C" in values else GRANULAR_KEYS
    out = []
    for key in keys:
        want, got = values[key], doubles.get(key)
        atol = BETA_ATOL if key == "BETA" else 0.0
        out.append((key, got, want, got is not None and abs(mpmath.mpf(got) - want) <= RTOL * abs(want) + atol))
    return out


def _short(text: str, limit: int = 300) -> str:
    """The first line of a message (the last one of a traceback), cut to limit characters (some are 600 kB)."""
    lines = text.strip().splitlines()
    first = lines[0] if lines else ""
    if first.startswith("Traceback"):
        first = f"traceback of {len(lines)} lines ending: {lines[-1]}"
    return first if len(first) <= limit else f"{first[:limit]}... ({len(first)} characters)"


def _param(path: Path, *others: Path):
    """A corpus file (and the files it is compared with) as a parameter, marked full unless all are DEFAULT_TIER."""
    full = any(p.name not in DEFAULT_TIER for p in (path, *others))
    return pytest.param(path, *others, id="=".join(p.name for p in (path, *others)), marks=pytest.mark.full if full else ())


@pytest.fixture(scope="module")
def derived(tmp_path_factory):
    """run(path) -> Run: each corpus file is derived at most once per module."""
    cache: dict[Path, Run] = {}

    def run(path: Path) -> Run:
        path = path.resolve()
        if path not in cache:
            cache[path] = run_derive(path, tmp_path_factory.mktemp(path.stem.replace("-", "_")) / "out")
        return cache[path]

    return run


@pytest.fixture(scope="module")
def oracle_values():
    cache: dict[Path, dict] = {}

    def values(path: Path) -> dict:
        if path not in cache:
            cache[path] = oracle.constants(path)
        return cache[path]

    return values


# ----------------------------------------------------------------------------- the corpus itself


def test_corpus_size_and_headers():
    """35-45 or so files, each opening with its source and its expected outcome."""
    assert len(FILES) >= 35
    for path in FILES:
        first = path.read_text().splitlines()[0]
        assert first.startswith("# Source:"), path.name
        expectation(path)


@pytest.mark.parametrize("path", [_param(p) for p in FILES])
def test_oracle_agrees_with_the_expectation(path):
    """The oracle derives exactly the files marked 'derive' and refuses the others."""
    exp = expectation(path)
    try:
        values = oracle.constants(path)
    except oracle.OracleRefusal as refusal:
        assert not exp.derive, f"the oracle refuses a file marked 'derive': {refusal}"
        return
    assert exp.derive, f"the oracle derives a file marked 'refuse' (h_c = {mpmath.nstr(values['H_C'], 12)})"
    if "GAMMA_STAR_K1" in values:  # two forms of the pair selection must agree (oracle self-check)
        assert abs(values["GAMMA_STAR"] - values["GAMMA_STAR_K1"]) < mpmath.mpf("1e-30") * values["GAMMA_STAR"]


@pytest.mark.parametrize("name, expected", [
    ("gov_paper.py", {"GAMMA_STAR": "0.574189", "AMPLITUDE": "1.13663", "A_C": "1.63866", "H_C": "1.65343",
                      "THETA_PLUS": "1.2897187", "THETA_MINUS": "-0.3876814", "BETA": "0.902037", "C0": "1.20689"}),
    ("ov_bando.py", {"GAMMA_STAR": "0.833333", "A_C": "2", "H_C": "2"}),
])
def test_oracle_reproduces_the_paper(name, expected):
    """The oracle gives the paper's printed constants (eqs. cp, result, order; Fig. 2) to the printed digits,
    and gamma* = 5/6 for V = 1."""
    values = oracle.constants(ROOT / "models" / name)
    for key, printed in expected.items():
        decimals = len(printed.split(".")[1]) if "." in printed else 0
        assert abs(values[key] - mpmath.mpf(printed)) <= mpmath.mpf(10) ** -decimals / 2, (key, values[key])
    if name == "ov_bando.py":
        assert abs(values["GAMMA_STAR"] - mpmath.mpf(5) / 6) < mpmath.mpf("1e-35")


@pytest.mark.parametrize("name", first_in_default(["gov_paper", "granular_paper", "ov_bando", "gov_f0_half", "gov_exp_back",
                                                   "granular_atan_exp"], first=2))
def test_oracle_matches_the_shipped_modules(name):
    """Two independent implementations: the oracle and the checked-in generated modules agree to 1e-25."""
    values = oracle.constants(ROOT / "models" / f"{name}.py")
    module = ast.parse((ROOT / "generated" / f"{name}.py").read_text())
    digits = next(ast.literal_eval(n.value) for n in module.body if isinstance(n, ast.Assign)
                  and getattr(n.targets[0], "id", "") == "CONSTANTS_30")
    keys = [k for k in (*TRAFFIC_KEYS, *GRANULAR_KEYS, "THETA_PLUS", "THETA_MINUS", "ETA", "RHO23", "RHO32", "RHO41")
            if k in values and k in digits]
    assert len(keys) >= 4
    for key in keys:
        want = mpmath.mpf(digits[key])
        assert abs(values[key] - want) <= mpmath.mpf("1e-25") * max(abs(want), 1), (key, values[key], want)


# ----------------------------------------------------------------------------- derive on the corpus


@pytest.mark.parametrize("path", [_param(p) for p in FILES])
def test_expected_outcome(path, derived):
    """derive files exit 0 and write a module; refused ones exit 2 in one line with the keyword, writing nothing."""
    exp, run = expectation(path), derived(path)
    first = _short(run.stderr)
    if exp.derive:
        assert run.status == 0, f"exit {run.status}: {first}"
        assert any(p.suffix == ".py" for p in run.written()), "no generated module"
        return
    lines = run.stderr.strip().splitlines()
    assert run.status == 2, f"exit {run.status} (expected 2): {first}"
    assert len(lines) == 1, f"{len(lines)} lines on stderr: {_short(run.stderr)} ... {_short(lines[-1]) if lines else ''}"
    assert any(k in lines[0] for k in exp.keywords), f"none of {exp.keywords} in: {_short(lines[0])}"
    assert not run.written(), f"wrote {[p.name for p in run.written()]}"


@pytest.mark.parametrize("path", [_param(p) for p in FILES if expectation(p).derive])
def test_constants_agree_with_the_oracle(path, derived, oracle_values):
    """H_C, A_C (T_C), C0, beta, gamma_pm, gamma*, A of the generated module against the oracle, RTOL = 1e-12."""
    run = derived(path)
    assert run.status == 0, f"derive exited {run.status}: {_short(run.stderr)}"
    doubles, _ = module_values(run)
    bad = [f"{key}: module {got!r}, oracle {mpmath.nstr(want, 17)}"
           for key, got, want, ok in compare(doubles, oracle_values(path)) if not ok]
    assert not bad, "; ".join(bad)


SAME_AS = [(p, expectation(p).same_as) for p in FILES if expectation(p).same_as]


@pytest.mark.parametrize("path, other", [_param(p, o) for p, o in SAME_AS])
def test_same_model_same_constants(path, other, derived):
    """A decimal means that decimal: 0.6 and Rational(3, 5) (or zeta = 2.0 and 2) give identical CONSTANTS_30."""
    a, b = derived(path), derived(other)
    assert a.status == 0 and b.status == 0, (a.status, b.status, _short(a.stderr), _short(b.stderr))
    assert module_values(a)[1] == module_values(b)[1]

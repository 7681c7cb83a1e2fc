"""Every user error of both command lines is one line naming the problem (exit 2), with the traceback only under
--debug; a numerical instability hints at dt; a failed noisy run is named."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from tests.cli.commands import EXIT_INPUT, SHORT_RUN, assert_refused, derive, digest, runtime

pytestmark = pytest.mark.slow  # main(argv) in the default tier, real processes in the second (tests/cli/commands.py)


# Tracebacks instead of one line


def _write_npz(path: Path) -> None:
    np.savez(path, metadata=np.array(json.dumps({"format": "hn-runtime checkpoint 1"})), r=np.zeros(64))


def _setup_files(proj: Path) -> None:
    text = (proj / "generated" / "gov_paper.py").read_bytes()
    (proj / "generated" / "trunc.py").write_bytes(text[: len(text) // 2])
    (proj / "generated" / "empty.py").write_bytes(b"")
    _write_npz(proj / "whole.npz")
    data = (proj / "whole.npz").read_bytes()
    (proj / "trunc.npz").write_bytes(data[: len(data) // 2])
    (proj / "empty.npz").write_bytes(b"")
    (proj / "rand.npz").write_bytes(np.random.default_rng(9).bytes(5000))
    (proj / "afile").write_text("a file, not a folder\n")
    (proj / "afolder").mkdir()


ONE_LINE = {  # case: (arguments, fragments the line must name, fragments it must not show)
    "simulate-granular-model": (["simulate", "granular_paper", *SHORT_RUN, "--out", "r.npz"], ["granular|traffic"], []),
    "truncated-generated-module": (["simulate", "generated/trunc.py", *SHORT_RUN, "--out", "r.npz"], [r"trunc\.py"], []),
    "empty-generated-module": (["simulate", "generated/empty.py", *SHORT_RUN, "--out", "r.npz"], [r"empty\.py"], []),
    "resume-truncated-npz": (["resume", "trunc.npz", "--out", "r.npz"], [r"trunc\.npz"], []),
    "resume-empty-npz": (["resume", "empty.npz", "--out", "r.npz"], [r"empty\.npz"], []),
    "init-file-truncated-npz": (["simulate", "gov_paper", *SHORT_RUN, "--init", "file", "--init-file", "trunc.npz",
                                 "--out", "r.npz"], [r"trunc\.npz"], []),
    "init-file-empty-npz": (["simulate", "gov_paper", *SHORT_RUN, "--init", "file", "--init-file", "empty.npz",
                             "--out", "r.npz"], [r"empty\.npz"], []),
    "random-bytes-checkpoint": (["resume", "rand.npz", "--out", "r.npz"], [r"rand\.npz"], ["pickle"]),
    "out-is-a-directory": (["simulate", "gov_paper", *SHORT_RUN, "--out", "afolder"], ["afolder"], []),
    "out-under-a-file": (["simulate", "gov_paper", *SHORT_RUN, "--out", "afile/r.npz"], ["afile"], []),
    "sample-interval-inf": (["simulate", "gov_paper", *SHORT_RUN, "--sample-interval", "inf", "--out", "r.npz"],
                            [r"sample.interval"], []),
    "checkpoint-interval-nan": (["simulate", "gov_paper", *SHORT_RUN, "--checkpoint", "ck.npz", "--checkpoint-interval", "nan",
                                 "--out", "r.npz"], [r"checkpoint.interval"], []),
    "seed-negative": (["simulate", "gov_paper", *SHORT_RUN, "--init", "uniform", "--seed", "-1", "--out", "r.npz"], ["seed"], []),
    "travelling-N-3": (["simulate", "gov_paper", "--N", "3", "--eps", "0.5", "--t-max", "1", "--init", "travelling",
                        "--out", "r.npz"], [r"\bN\b"], []),
}


@pytest.mark.parametrize("case", sorted(ONE_LINE))
def test_user_error_is_one_line(run, proj, case):
    """Issue 9: "Tracebacks instead of one line (exit 1, which derive documents as "drift"): `simulate
    granular_paper`, ..., truncated or empty generated modules, truncated or empty `.npz` for `resume` /
    `--init-file` (BadZipFile, EOFError), `--out` to a directory or under a file, `--sample-interval inf`,
    `--checkpoint-interval nan`, `--seed -1`, `--init travelling --N 3`" -- and "random bytes as a checkpoint get
    numpy's "pickled data, load unsafely" text"."""
    _setup_files(proj)
    args, fragments, forbidden = ONE_LINE[case]
    r = run(runtime(*args), proj)
    assert_refused(r, "runtime", *fragments, forbidden=tuple(forbidden))
    assert not (proj / "r.npz").exists()



def test_a_new_run_does_not_replace_a_checkpoint(run, proj):
    """Re-running an interrupted command with the same --checkpoint restarted from t = 0 and overwrote a checkpoint
    further along without a word: refused, naming resume and --force, the checkpoint untouched."""
    args = ("simulate", "gov_paper", *SHORT_RUN, "--checkpoint", "ck.npz", "--checkpoint-interval", "1", "--out", "r.npz")
    assert run(runtime(*args), proj).returncode == 0
    saved = digest(proj / "ck.npz")
    (proj / "r.npz").unlink()
    r = run(runtime(*args), proj)
    assert_refused(r, "runtime", r"--checkpoint ck\.npz: holds a run saved at t = 1 of 2", r"resume ck\.npz",
                   "--force to start over")
    assert digest(proj / "ck.npz") == saved and not (proj / "r.npz").exists()
    assert run(runtime(*args, "--force"), proj).returncode == 0


def test_derive_out_is_an_existing_file(run, proj):
    """Issue 9: "`derive --out <existing file>`" (a traceback instead of one line)."""
    (proj / "afile").write_text("a file, not a folder\n")
    r = run(derive("models/ov_bando.py", "--out", "afile"), proj, timeout=120)
    assert_refused(r, "derive", "afile")
    assert (proj / "afile").read_text() == "a file, not a folder\n"


@pytest.mark.parametrize("program", ["runtime", "derive"])
def test_debug_shows_the_traceback(run, proj, program):
    """Issue 9: "one top-level error boundary per CLI (user errors are one line; `--debug` shows the traceback)"."""
    if program == "runtime":
        args = runtime("simulate", "gov_paper", *SHORT_RUN, "--init", "uniform", "--seed", "-1", "--out", "r.npz", "--debug")
    else:
        args = derive("missing_model.py", "--out", "out", "--debug")
    r = run(args, proj)
    assert r.returncode == EXIT_INPUT and "Traceback" in r.stderr, r.describe()


# =============================================================================================
# Smaller


@pytest.mark.parametrize("case", ["dt", "a"])
def test_numerical_instability_hints_at_dt(run, proj, case):
    """Issue 9: "a numerical instability (`--dt 10`, `--a 100`) is called a "collision" with no hint at dt"."""
    if case == "dt":
        args = ["--eps", "0.5", "--dt", "10", "--sample-interval", "10", "--t-max", "100"]
    else:
        args = ["--a", "100", "--t-max", "10"]
    r = run(runtime("simulate", "gov_paper", "--N", "32", *args, "--out", "r.npz"), proj)
    assert_refused(r, "runtime", r"\bdt\b")


@pytest.mark.full
def test_noisy_run_failure_names_the_run(run, proj, runslow):
    """Issue 9: "noisy-run failures print `np.float64(...)` and no run index" -- the same run is named whatever the
    number of workers (in-process, and in the second tier also on a 2-worker cluster)."""
    lines = []
    for workers in ("1", "2") if runslow else ("1", "1"):
        r = run(runtime("spectrum", "granular_paper", "--N", "32", "--runs", "4", "--t-max", "256", "--X", "5",
                        "--workers", workers, "--out", "s.npz"), proj)
        lines.append(assert_refused(r, "runtime", r"\brun \d+", forbidden=(r"np\.float64",)))
    runs = [re.search(r"\brun (\d+)", line).group(1) for line in lines]
    assert runs[0] == runs[1], f"different runs named with 1 and 2 workers: {lines}"


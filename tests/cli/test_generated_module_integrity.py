"""A model file that exits, or a generated module edited by hand, is noticed: refused in one line, never a silent
pass; results and checkpoints record the generated file's hash, and a resume refuses a changed module."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tests.cli.commands import (
    EXIT_DRIFT,
    EXIT_INPUT,
    SHORT_ENSEMBLE,
    SHORT_RUN,
    assert_refused,
    derive,
    digest,
    model_text,
    npz_metadata,
    runtime,
)

pytestmark = pytest.mark.slow  # main(argv) in the default tier, real processes in the second (tests/cli/commands.py)


EXITING_MODEL = "import sys\nsys.exit(0)\n"


def test_model_calling_sys_exit_is_an_unusable_model(run, proj):
    """Issue 9: "A model file that calls `sys.exit(0)` ends derive with exit 0 and no output; later models on the
    command line are skipped"."""
    (proj / "exiting.py").write_text(EXITING_MODEL)
    r = run(derive("exiting.py", "models/ov_bando.py", "--out", "out"), proj, timeout=120)
    assert_refused(r, "derive", r"exiting\.py", "exit")
    assert not (proj / "out" / "exiting.py").exists()


def test_sys_exit_in_a_model_does_not_make_check_pass(run, proj):
    """Issue 9: "and a `--check` run passes although a module has drifted.\""""
    (proj / "exiting.py").write_text(EXITING_MODEL)
    drifted = proj / "drifted"
    drifted.mkdir()
    text = (proj / "generated" / "gov_paper.py").read_text()
    (drifted / "gov_paper.py").write_text(text.replace("GAMMA_STAR = ", "GAMMA_STAR = 1 + "))
    r = run(derive("exiting.py", "models/gov_paper.py", "--out", drifted, "--check"), proj, timeout=120)
    assert r.returncode in (EXIT_DRIFT, EXIT_INPUT), f"--check passed:\n{r.describe()}"


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, f"{old!r} not in {path}"
    path.write_text(text.replace(old, new, 1))


def test_hand_edited_generated_module_is_noticed(run, proj):
    """Issue 9: "A hand-edited generated module is used without a word (a changed `A_C` runs ...)" -- "the runtime
    should notice a module that no longer matches what derive wrote"."""
    module = proj / "generated" / "gov_paper.py"
    line = next(x for x in module.read_text().splitlines() if x.startswith("A_C = "))
    _edit(module, line, "A_C = 1.7")
    r = run(runtime("simulate", "gov_paper", *SHORT_RUN, "--out", "r.npz"), proj)
    assert_refused(r, "runtime", r"gov_paper\.py", "edit|modif|chang|match|differ|hash|sha")
    assert not (proj / "r.npz").exists()


@pytest.mark.full
def test_results_and_checkpoints_record_the_generated_files_hash(run, proj):
    """Issue 9: "Results and checkpoints should record the generated file's own hash" (suggested key:
    ``generated_sha256``; the test looks for the value anywhere in the metadata)."""
    r = run(runtime("simulate", "gov_paper", "--N", "32", "--eps", "0.5", "--t-max", "3", "--checkpoint", "ck.npz",
                    "--checkpoint-interval", "1", "--out", "r.npz"), proj)
    assert r.returncode == 0, r.describe()
    r2 = run(runtime("spectrum", "granular_paper", *SHORT_ENSEMBLE, "--out", "s.npz"), proj)
    assert r2.returncode == 0, r2.describe()
    for result, module in (("r.npz", "gov_paper"), ("ck.npz", "gov_paper"), ("s.npz", "granular_paper")):
        meta = json.dumps(npz_metadata(proj / result))
        assert digest(proj / "generated" / f"{module}.py") in meta, f"{result} does not record the hash of {module}.py"


def test_resume_refuses_a_checkpoint_whose_module_changed(run, proj):
    """Issue 9: "a changed `site` resumes a checkpoint "bitwise" to a different result"."""
    r = run(runtime("simulate", "gov_paper", "--N", "32", "--eps", "0.5", "--t-max", "6", "--checkpoint", "ck.npz",
                    "--checkpoint-interval", "2", "--out", "r1.npz"), proj)
    assert r.returncode == 0 and (proj / "ck.npz").exists(), r.describe()
    _edit(proj / "generated" / "gov_paper.py", "return t0 + 0.96402758007581688", "return t0 + 0.97402758007581688")
    r = run(runtime("resume", "ck.npz", "--out", "r2.npz"), proj)
    assert_refused(r, "runtime", r"gov_paper")
    assert not (proj / "r2.npz").exists()


def test_simulate_refuses_a_model_file_without_executing_it(run, proj):
    """Issue 9: "`simulate models/gov_paper.py` (it also executes the file)"."""
    marker = proj / "executed"
    (proj / "models" / "mine.py").write_text(f"open({str(marker)!r}, 'w').close()\n" + model_text("gov_paper"))
    r = run(runtime("simulate", "models/mine.py", *SHORT_RUN, "--out", "r.npz"), proj)
    assert_refused(r, "runtime", r"mine\.py")
    assert not marker.exists(), "the model file was executed"


"""Outputs never replace a file the project did not write (generated modules, model files, another model's record,
a full record by a quick one) unless --force; a result is replaced by the next run; written files follow the umask."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from tests.cli.commands import (
    FULL_RECORD,
    SHORT_ENSEMBLE,
    SHORT_RUN,
    assert_refused,
    derive,
    digest,
    model_text,
    npz_metadata,
    runtime,
    tree_digest,
)

pytestmark = pytest.mark.slow  # main(argv) in the default tier, real processes in the second (tests/cli/commands.py)


GUARDED_TARGETS = {
    "simulate-onto-generated-module": (["simulate", "gov_paper", *SHORT_RUN], "generated/gov_paper.py"),
    "simulate-onto-model-file": (["simulate", "gov_paper", *SHORT_RUN], "models/gov_paper.py"),
    "spectrum-onto-py": (["spectrum", "granular_paper", *SHORT_ENSEMBLE], "generated/granular_paper.py"),
    "simulate-onto-foreign-file": (["simulate", "gov_paper", *SHORT_RUN], "notes.txt"),
}


@pytest.mark.parametrize("case", sorted(GUARDED_TARGETS))
def test_output_guard_refuses_files_it_did_not_write(run, proj, case):
    """Issue 9: "`simulate --out generated/gov_paper.py` (or `models/gov_paper.py`, or `spectrum --out ...py`)
    replaces the file with a zip, exit 0." -- "one output-path guard for every command (refuse `.py` targets and
    files this project did not write, unless `--force`)"."""
    args, target = GUARDED_TARGETS[case]
    path = proj / target
    if not path.exists():
        path.write_text("my own notes\n")
    before = digest(path)
    r = run(runtime(*args, "--out", target), proj)
    assert_refused(r, "runtime", re.escape(Path(target).name))
    assert digest(path) == before, f"{target} was replaced"


def test_output_guard_force_overwrites_a_foreign_file(run, proj):
    """Issue 9: "refuse `.py` targets and files this project did not write, unless `--force`"."""
    (proj / "notes.txt").write_text("my own notes\n")
    r = run(runtime("simulate", "gov_paper", *SHORT_RUN, "--out", "notes.txt", "--force"), proj)
    assert r.returncode == 0, r.describe()
    assert npz_metadata(proj / "notes.txt")["model"] == "gov_paper"


def test_output_guard_lets_a_result_be_replaced_by_a_new_run(run, proj):
    """Issue 9 (the guard must not get in the way): "refuse ... files this project did not write" -- a result this
    project wrote may be replaced by the next run without --force."""
    for _ in range(2):
        r = run(runtime("simulate", "gov_paper", *SHORT_RUN, "--out", "r.npz"), proj)
        assert r.returncode == 0, r.describe()


def test_derive_refuses_a_name_that_belongs_to_another_model(run, proj):
    """Issue 9: "`derive` overwrites other models' outputs: a user model with `name = "gov_paper"` replaces the
    shipped `generated/gov_paper.py`"."""
    (proj / "mine.py").write_text(model_text("ov_bando", "gov_paper"))
    before = tree_digest(proj / "generated")
    r = run(derive("mine.py"), proj, timeout=120)
    assert_refused(r, "derive", "gov_paper")
    assert tree_digest(proj / "generated") == before


def test_derive_refuses_to_overwrite_a_model_file(run, proj):
    """Issue 9: "with `--out models` it overwrites `models/gov_paper.py`"."""
    (proj / "mine.py").write_text(model_text("ov_bando", "gov_paper"))
    before = tree_digest(proj / "models")
    r = run(derive("mine.py", "--out", "models"), proj, timeout=120)
    assert_refused(r, "derive", "gov_paper")
    assert tree_digest(proj / "models") == before


def test_derive_refuses_two_models_with_one_name(run, proj):
    """Issue 9: "two models with the same name in one call silently keep the last"."""
    (proj / "a.py").write_text(model_text("ov_bando", "twin"))
    (proj / "b.py").write_text(model_text("gov_paper", "twin"))
    r = run(derive("a.py", "b.py", "--out", "out"), proj, timeout=120)
    assert_refused(r, "derive", "twin")
    assert not (proj / "out" / "twin.py").exists()


def test_validate_refuses_a_folder_holding_another_models_validation(run, proj):
    """Issue 9: "`validate B --out <folder holding A's validation>` replaces A's report or mixes both models'
    files"."""
    before = tree_digest(proj / FULL_RECORD)
    r = run(runtime("validate", "granular_paper", "--quick", "--out", FULL_RECORD), proj, timeout=20)
    assert_refused(r, "runtime", "gov_paper")
    assert tree_digest(proj / FULL_RECORD) == before


def test_quick_validate_refuses_to_replace_a_full_record(run, proj):
    """Issue 9: "`validate gov_paper --quick --out docs/validation/gov_paper` silently replaces the checked-in full
    record"."""
    before = tree_digest(proj / FULL_RECORD)
    r = run(runtime("validate", "gov_paper", "--quick", "--out", FULL_RECORD), proj, timeout=20)
    assert_refused(r, "runtime", "quick|full")
    assert tree_digest(proj / FULL_RECORD) == before



@pytest.mark.parametrize("command", ["simulate", pytest.param("spectrum", marks=pytest.mark.full), "derive"])
def test_outputs_respect_the_umask(run, proj, command):
    """Issue 9: "results are written with mode 0600" -- with umask 022 every written file is 0644."""
    if command == "simulate":
        args, files = runtime("simulate", "gov_paper", "--N", "32", "--eps", "0.5", "--t-max", "3", "--checkpoint", "ck.npz",
                              "--checkpoint-interval", "1", "--out", "r.npz"), ["r.npz", "ck.npz"]
    elif command == "spectrum":
        args, files = runtime("spectrum", "granular_paper", *SHORT_ENSEMBLE, "--out", "s.npz"), ["s.npz"]
    else:
        args, files = derive("models/ov_bando.py", "--out", "out"), ["out/ov_bando.py", "out/ov_bando.md"]
    r = run(args, proj, umask=0o022, timeout=120)
    assert r.returncode == 0, r.describe()
    modes = {f: oct((proj / f).stat().st_mode & 0o777) for f in files}
    assert set(modes.values()) == {oct(0o644)}, modes



def test_a_signal_while_the_write_probe_exists_leaves_no_probe(tmp_path, monkeypatch):
    """SIGTERM between creating the folder's write probe and removing it left .hn-write-test.* behind (seen once on a
    busy core): signals are held across it and raised after."""
    import signal
    import tempfile as tempfile_module

    from runtime.core import outputs, signals

    real = tempfile_module.mkstemp

    def mkstemp_then_signal(*args, **kwargs):
        made = real(*args, **kwargs)
        signals._handler(signal.SIGTERM, None)  # as if SIGTERM arrived right after the probe was created
        return made

    monkeypatch.setattr(outputs.tempfile, "mkstemp", mkstemp_then_signal)
    with pytest.raises(signals.Interrupted), signals.interruptible():
        outputs.check_output_file(tmp_path / "run.npz")
    assert [p.name for p in tmp_path.iterdir()] == []

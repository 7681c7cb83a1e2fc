"""The safety machinery of issue 9 from the inside: work-bounded chunks change no number, an interrupt
checkpoints a consistent state (inside a sample too) that resumes bitwise, the loader and the output
guard refuse what they should. The black-box cases are in tests/cli/test_careless_user.py."""

from __future__ import annotations

import os
import shutil
import signal
from dataclasses import replace
from importlib import import_module

import numpy as np
import pytest

from runtime.core import signals
from runtime.core.errors import Interrupted, UsageError
from runtime.core.loader import load_generated
from runtime.core.outputs import check_output_file, check_output_folder, staged_folder
from runtime.granular.run import NoisySetup, run_noisy
from runtime.traffic.simulate import resume, simulate
from runtime.traffic.stepper import stepper_for
from tests.conftest import ROOT

PAPER = ROOT / "generated" / "gov_paper.py"
sim = import_module("runtime.traffic.simulate")  # the modules (the packages export functions of the same names)
runs = import_module("runtime.core.runs")


def _same(a, b) -> None:
    for k in ("r", "v", "h_max", "h_min", "snapshots"):
        np.testing.assert_array_equal(getattr(a, k), getattr(b, k), err_msg=k)


def test_chunks_inside_a_sample_change_nothing(monkeypatch):
    """With calls of 5 steps (a sample is 16), the run is bitwise the run of whole-sample calls."""
    whole = simulate(PAPER, 32, eps=0.5, t_max=40.0, snapshot_interval=10.0)
    monkeypatch.setattr(runs, "WORK", 32 * 5)
    split = simulate(PAPER, 32, eps=0.5, t_max=40.0, snapshot_interval=10.0)
    _same(whole, split)


def test_an_interrupt_checkpoints_inside_a_sample_and_resumes_bitwise(monkeypatch, tmp_path):
    """SIGINT under interruptible(), arriving during a compiled call: the call and its bookkeeping finish, the
    state (inside a sample: calls of 7 steps, samples of 16) is checkpointed, Interrupted says so, and resume
    ends where an uninterrupted run ends."""
    full = simulate(PAPER, 32, eps=0.5, t_max=40.0, snapshot_interval=10.0)
    monkeypatch.setattr(runs, "WORK", 32 * 7)
    real = stepper_for(PAPER)
    calls = []

    class Interrupting:  # the real stepper, and a SIGINT from inside its 40th call
        model = real.model

        def advance_steps(self, *args):
            out = real.advance_steps(*args)
            calls.append(1)
            if len(calls) == 40:
                os.kill(os.getpid(), signal.SIGINT)
            return out

    monkeypatch.setattr(sim, "stepper_for", lambda model: Interrupting())
    ck = tmp_path / "ck.npz"
    with pytest.raises(Interrupted) as err, signals.interruptible():
        simulate(PAPER, 32, eps=0.5, t_max=40.0, snapshot_interval=10.0, checkpoint=ck, checkpoint_interval=20.0)
    state = runs.Run.load(ck, sim.STATE_ARRAYS)
    assert state.substeps > 0, "the interrupt did not land inside a sample"
    t = (state.done * 16 + state.substeps) / 16
    assert err.value.signal_name == "SIGINT" and f"checkpoint {ck} at t = {t:g} kept" in err.value.detail
    monkeypatch.undo()
    _same(resume(ck), full)


def test_noisy_chunks_change_nothing(monkeypatch):
    setup = NoisySetup(N=16, t_max=64.0)
    whole = run_noisy("granular_paper", setup, 5)
    monkeypatch.setattr(runs, "WORK", 16 * 16 * 3)  # three samples per call
    split = run_noisy("granular_paper", setup, 5)
    for k in ("rho", "mean_h", "modes", "detector", "x_cm", "h_final"):
        np.testing.assert_array_equal(whole[k], split[k], err_msg=k)


def test_setup_refuses_a_fractional_record_and_too_much_memory():
    with pytest.raises(UsageError, match=r"t_max = 64\.5 is not a whole multiple"):
        NoisySetup(N=16, t_max=64.5).check("granular_paper")
    with pytest.raises(UsageError, match=r"needs about .* of memory"):
        replace(NoisySetup(), t_max=1e13).check("granular_paper")


def test_loader_refuses_edited_truncated_and_foreign_files(tmp_path):
    text = (ROOT / "generated" / "ov_bando.py").read_text()
    (tmp_path / "edited.py").write_text(text.replace("A_C = ", "A_C = 0.1 + ", 1))
    (tmp_path / "cut.py").write_text(text[: len(text) // 3])
    shutil.copy(ROOT / "models" / "ov_bando.py", tmp_path / "model.py")
    (tmp_path / "empty.py").write_text("")
    for name, message in (("edited", "changed after derive wrote it"), ("cut", "changed after derive wrote it"),
                          ("model", "not a generated module"), ("empty", "not a generated module")):
        with pytest.raises(UsageError, match=message):
            load_generated(tmp_path / f"{name}.py")
    (tmp_path / "intact.py").write_text(text)
    assert load_generated(tmp_path / "intact.py").MODEL["name"] == "ov_bando"


def test_output_guard(tmp_path):
    result = simulate(PAPER, 32, eps=0.5, t_max=2.0).save(tmp_path / "r.npz")
    assert check_output_file(result) == result  # a result this runtime wrote may be replaced
    (tmp_path / "notes.txt").write_text("mine")
    for target, message in ((tmp_path / "x.py", r"\.py"), (tmp_path, "is a folder"),
                            (tmp_path / "notes.txt", "not a result this runtime wrote"),
                            (tmp_path / "notes.txt" / "r.npz", "not a folder")):
        with pytest.raises(UsageError, match=message):
            check_output_file(target)
    assert check_output_file(tmp_path / "notes.txt", force=True)


def test_validation_folder_guard_and_staging(tmp_path):
    record = tmp_path / "v"
    with staged_folder(record) as staging:
        (staging / "report.md").write_text("full report")
        (staging / "validation.json").write_text('{"model": "gov_paper", "quick": false, "files": ["report.md"]}')
    assert check_output_folder(record, "gov_paper", quick=False) == record
    with pytest.raises(UsageError, match="full validation"):
        check_output_folder(record, "gov_paper", quick=True)
    with pytest.raises(UsageError, match="'gov_paper', not of 'ov_bando'"):
        check_output_folder(record, "ov_bando", quick=False)
    with pytest.raises(KeyboardInterrupt), staged_folder(record) as staging:
        (staging / "report.md").write_text("half a report")
        raise KeyboardInterrupt
    assert sorted(p.name for p in record.iterdir()) == ["report.md", "validation.json"]
    assert (record / "report.md").read_text() == "full report"


def test_deferred_holds_a_signal_until_the_block_ends():
    seen = []
    with pytest.raises(Interrupted), signals.interruptible():
        with signals.deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            seen.append("still running")
        seen.append("not reached")
    assert seen == ["still running"]

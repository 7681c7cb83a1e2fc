"""One checkpoint and stop mechanism for both families (runtime.core.runs) and one result type
(runtime.core.results.Result): noisy runs checkpoint, stop and resume bitwise like simulations."""

from __future__ import annotations

import os
import signal
from importlib import import_module

import numpy as np
import pytest

import runtime
from runtime.core import signals
from runtime.core.errors import Interrupted, UsageError
from runtime.core.results import Result
from runtime.granular.run import STATE_ARRAYS, NoisySetup, run_noisy
from runtime.granular.stepper import stepper_for

runs = import_module("runtime.core.runs")
noisy = import_module("runtime.granular.run")
SETUP = NoisySetup(N=16, t_max=64.0, X=0.02)


def _same(a: Result, b: Result) -> None:
    assert set(a) == set(b)
    for k in a:
        np.testing.assert_array_equal(a[k], b[k], err_msg=k)


@pytest.mark.parametrize("noise", ["uniform", "gaussian"])
def test_a_checkpointed_noisy_run_resumes_bitwise(tmp_path, noise):
    """Checkpoints every 16 time units change nothing; the checkpoint of t = 48 holds the generator's state, and
    resuming it ends bitwise where the uninterrupted run ends."""
    setup = NoisySetup(N=16, t_max=64.0, X=0.02, noise=noise)
    full = run_noisy("granular_paper", setup, 3)
    ck = tmp_path / "ck.npz"
    checkpointed = run_noisy("granular_paper", setup, 3, checkpoint=ck, checkpoint_interval=16.0)
    _same(full, checkpointed)
    state = runs.Run.load(ck, STATE_ARRAYS)
    assert (state.family, state.done, state.substeps) == ("granular", 48, 0)
    assert state.rng is not None and state.rng.bit_generator.state["bit_generator"] == "PCG64"
    resumed = runtime.resume(ck)  # the family is looked up from the checkpoint
    _same(full, resumed)
    assert resumed.metadata["seed"] == full.metadata["seed"] and resumed.metadata["setup"] == full.metadata["setup"]


def test_an_interrupt_inside_a_sample_checkpoints_a_noisy_run(monkeypatch, tmp_path):
    """SIGINT under interruptible() during a compiled call of 7 steps (samples of 16): the run stops after the call
    inside a sample, saves it with the generator as it was after the call's draws, and resumes bitwise."""
    full = run_noisy("granular_paper", SETUP, 8)
    monkeypatch.setattr(runs, "WORK", SETUP.N * 7)
    real = stepper_for("granular_paper")
    calls = []

    class Interrupting:  # the real stepper, and a SIGINT from inside its 30th call
        model = real.model

        def workspace(self, n):
            return real.workspace(n)

        def advance_steps(self, *args):
            out = real.advance_steps(*args)
            calls.append(1)
            if len(calls) == 30:
                os.kill(os.getpid(), signal.SIGINT)
            return out

    monkeypatch.setattr(noisy, "stepper_for", lambda model: Interrupting())
    ck = tmp_path / "ck.npz"
    with pytest.raises(Interrupted) as err, signals.interruptible():
        run_noisy("granular_paper", SETUP, 8, checkpoint=ck, checkpoint_interval=32.0)
    state = runs.Run.load(ck, STATE_ARRAYS)
    assert state.step == 30 * 7 and state.substeps > 0, "the interrupt did not land inside a sample"
    assert f"checkpoint {ck} at t = {30 * 7 / 16:g} kept" in err.value.detail
    monkeypatch.undo()
    _same(runtime.resume(ck), full)


def test_one_result_type_round_trips_for_both_families(tmp_path):
    noisy_run = run_noisy("granular_paper", SETUP, 1)
    sim = runtime.simulate("gov_paper", 32, eps=0.5, t_max=4.0)
    for res, kind, family in ((noisy_run, "noisy run", "granular"), (sim, "simulation", "traffic")):
        assert type(res) is Result and res.metadata["kind"] == kind and res.metadata["family"] == family
        back = Result.load(res.save(tmp_path / f"{family}.npz"))
        _same(res, back)
        assert back.metadata == res.metadata
    assert noisy_run["rho"] is noisy_run.rho and sim.h_max is sim["h_max"]
    with pytest.raises(UsageError, match="no nothing array"):
        Result.load(tmp_path / "traffic.npz", ("r", "nothing"))


def test_a_checkpoint_of_the_other_family_is_named(tmp_path):
    ck = tmp_path / "ck.npz"
    run_noisy("granular_paper", SETUP, 2, checkpoint=ck, checkpoint_interval=32.0)
    with pytest.raises(UsageError, match="a checkpoint of a granular run, not of a traffic run"):
        runtime.traffic.resume(ck)


def test_a_setup_of_numpy_integers_saves_and_checkpoints(tmp_path):
    """NoisySetup accepts numpy integers (N, modes); their metadata is written as plain JSON (it raised TypeError
    at Result.save and at the first checkpoint, after the run's work was done)."""
    setup = NoisySetup(N=np.int64(16), t_max=4.0, X=0.02, modes=tuple(np.arange(1, 3)))
    ck = tmp_path / "ck.npz"
    res = run_noisy("granular_paper", setup, 3, checkpoint=ck, checkpoint_interval=1.0)
    back = Result.load(res.save(tmp_path / "out.npz"))
    assert back.metadata["setup"]["N"] == 16 and back.metadata["setup"]["modes"] == [1, 2]
    assert runs.Run.load(ck, STATE_ARRAYS).problem["N"] == 16

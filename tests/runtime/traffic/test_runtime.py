"""The RK4 simulator: order of accuracy, invariants (the compiled loop against plain Python: tests/runtime/core/test_contract.py),
results on disk, seeding, blow-up reports, bad input, and a short validation against theory."""

from __future__ import annotations

import re

import numpy as np
import pytest
from numba import njit

from runtime.cli import main as runtime_main
from runtime.traffic.initial import paper_profile
from runtime.traffic.simulate import Result, SimulationError, simulate
from runtime.traffic.stepper import new_workspace, stepper_for
from tests.conftest import ROOT, load_generated

PAPER = ROOT / "generated" / "gov_paper.py"


def test_paper_profile_has_zero_mean():
    for n in (32, 64, 100, 257):
        r = paper_profile(n)
        assert abs(r.sum()) < 1e-12
        raw = 18.7 / n * (np.tanh(np.arange(n) - n / 4) - np.tanh(np.arange(n) - 3 * n / 4) - 1)
        np.testing.assert_allclose(r - r.mean(), raw - raw.mean(), atol=1e-14)


def test_rk4_error_scales_as_dt_to_the_fourth():
    def final(dt):
        return simulate(PAPER, 16, eps=0.5, dt=dt, t_max=4.0, sample_interval=1.0).r

    reference = final(2.0**-8)
    errors = [np.max(np.abs(final(dt) - reference)) for dt in (2.0**-2, 2.0**-3, 2.0**-4)]
    ratios = [errors[i] / errors[i + 1] for i in range(2)]
    for ratio in ratios:
        assert 12 < ratio < 20, ratios  # 2^4 = 16 for a fourth-order method


def test_blow_up_is_reported_by_step_and_car():
    """A non-finite value stops the run after the step that produced it (status 1, first bad car);
    a headway <= 0 does too (status 2), and the state is left as it was after that step."""
    mod = load_generated("gov_paper")
    stepper = stepper_for(mod)
    n, h = 16, mod.H_C
    hmax, hmin = np.empty(4), np.empty(4)
    r, v = np.zeros(n), np.zeros(n)
    r[5] = 0.5  # with a drag of 1e308 the slopes of the cars near car 5 overflow in the first step
    status, step, car = stepper.advance(r, v, 1e308, h, 2.0**-4, 4, 8, new_workspace(n), hmax, hmin)
    bad = ~(np.isfinite(r) & np.isfinite(v))
    assert (status, step) == (1, 1) and bad[car] and not bad[:car].any()
    r, v = np.zeros(n), np.zeros(n)
    v[9], v[10] = -40.0, 40.0  # car 9 closes its headway within the first few steps
    status, step, car = stepper.advance(r, v, 1.0, h, 2.0**-4, 4, 8, new_workspace(n), hmax, hmin)
    assert (status, car) == (2, 9) and 1 <= step < 32 and h + r[9] <= 0.0 < h + np.delete(r, 9).min()


def test_the_model_pass_of_the_stepper_is_vectorised():
    """The pass that evaluates the model (a tanh per car) must compile to SIMD arithmetic: a scalar
    libm call or a branch in the emitted _tanh would quietly make every run several times slower."""
    evaluate = stepper_for(load_generated("gov_paper")).compiled.evaluate
    options = {k: v for k, v in evaluate.targetoptions.items() if k not in ("cache", "nopython")}  # cached code has no IR to show
    fresh = njit(**options)(evaluate.py_func)
    y, g = np.full(64, 1.6), np.empty(64)
    fresh(y, (g,), np.empty(0))
    body = fresh.inspect_llvm(fresh.signatures[0]).split("\ndefine")[1]  # evaluate itself, not its wrappers
    assert re.search(r"fdiv [^\n]*<\d+ x double>", body), "the tanh division is not vectorised"
    assert not re.search(r"call [^\n]*double @(?!llvm\.)", body), "a scalar function call is left in the model pass"


def test_mean_headway_is_conserved():
    res = simulate(PAPER, 64, eps=0.25, t_max=2000.0)
    assert abs(res.r.sum()) < 1e-10
    assert abs(res.v.sum()) < 1e-10


def test_result_round_trip_and_metadata(tmp_path):
    res = simulate(PAPER, 32, eps=0.5, t_max=20.0, init="uniform", seed=12345)
    path = res.save(tmp_path / "run.npz")
    back = Result.load(path)
    np.testing.assert_array_equal(back.r, res.r)
    np.testing.assert_array_equal(back.h_max, res.h_max)
    meta = back.metadata
    assert meta["model"] == "gov_paper" and meta["seed"] == 12345
    assert meta["model_sha256"] == load_generated("gov_paper").MODEL["sha256"]
    assert meta["parameters"]["N"] == 32 and meta["parameters"]["eps"] == 0.5
    assert meta["runtime_version"]
    with np.load(path, allow_pickle=False) as data:  # loadable without pickle
        assert set(data.files) == {"t", "h_max", "h_min", "r", "v", "snap_t", "snapshots", "distance", "shift", "metadata"}


def test_seeded_runs_are_reproducible():
    a = simulate(PAPER, 32, eps=0.5, t_max=50.0, init="uniform", seed=1)
    b = simulate(PAPER, 32, eps=0.5, t_max=50.0, init="uniform", seed=1)
    c = simulate(PAPER, 32, eps=0.5, t_max=50.0, init="uniform", seed=2)
    np.testing.assert_array_equal(a.r, b.r)
    assert not np.array_equal(a.r, c.r)
    assert simulate(PAPER, 32, eps=0.5, t_max=1.0, init="uniform").metadata["seed"] is not None  # entropy recorded


def test_collision_stops_the_run_with_time_car_and_value(tmp_path, capsys):
    with pytest.raises(SimulationError, match=r"run stopped at t = [0-9.]+ \(step \d+\): car \d+ has a headway <= 0"):
        simulate(PAPER, 32, a=0.3, t_max=3000.0)
    out = tmp_path / "run.npz"
    simulate(PAPER, 32, eps=0.5, t_max=2.0).save(out)  # a previous result (the output guard lets a run replace it)
    before = out.read_bytes()
    assert runtime_main(["simulate", "gov_paper", "--N", "32", "--a", "0.3", "--t-max", "3000", "--out", str(out)]) == 2
    assert "run stopped at t = " in capsys.readouterr().err
    assert out.read_bytes() == before


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_cars": 2, "eps": 0.5}, "N = 2: need an integer >= 3"),
        ({"n_cars": 32, "eps": 0.5, "dt": 0.0}, "dt must be a positive"),
        ({"n_cars": 32, "eps": 0.5, "dt": -0.1}, "dt must be a positive"),
        ({"n_cars": 32, "eps": 1.2}, "eps must lie in"),
        ({"n_cars": 32, "a": -1.0}, "drag a must be a positive"),
        ({"n_cars": 32, "eps": 0.5, "h": -1.0}, "mean headway h must be a positive"),
        ({"n_cars": 32, "eps": 0.5, "sample_interval": 0.1}, "multiple of dt"),
        ({"n_cars": 32, "eps": 0.5, "init": "bogus"}, "unknown init"),
        ({"n_cars": 32}, "exactly one of eps and a"),
        ({"n_cars": 32, "eps": 0.5, "init": "state"}, "init .state. needs state"),
    ],
)
def test_bad_parameters_are_named(kwargs, message):
    with pytest.raises(SimulationError, match=message):
        simulate(PAPER, **kwargs)


def test_unknown_model_and_corrupt_input_file(tmp_path, capsys):
    assert runtime_main(["simulate", "no_such_model", "--N", "32", "--eps", "0.5", "--out", str(tmp_path / "o.npz")]) == 2
    assert "no generated module" in capsys.readouterr().err
    bad = tmp_path / "corrupt.npz"
    bad.write_bytes(b"not an npz")
    with pytest.raises(SimulationError, match="not a readable simulation result"):
        simulate(PAPER, 32, eps=0.5, init="file", init_file=bad)
    assert not (tmp_path / "o.npz").exists()


def test_continuation_rescales_amplitude_and_length(tmp_path):
    coarse = simulate(PAPER, 32, eps=0.5, t_max=200.0)
    path = coarse.save(tmp_path / "coarse.npz")
    fine = simulate(PAPER, 64, eps=0.25, t_max=1.0, init="continue", init_file=path)
    assert abs(fine.r.sum()) < 1e-10
    spread_coarse = coarse.r.max() - coarse.r.min()
    assert fine.h_max[0] - fine.h_min[0] == pytest.approx(spread_coarse / 2, rel=0.05)


@pytest.mark.parametrize(("eps", "n_cars", "t_max"), [(0.5, 32, 4000.0), (0.25, 64, 4000.0)])
def test_steady_amplitude_on_the_coexistence_curve(eps, n_cars, t_max):
    """The jam amplitude (h_max - h_min)/(2 eps) meets A up to the O(eps^2) correction of the theory.

    Measured: 0.53 eps^2 at eps = 1/4 and 1/8 (relative), 0.8 eps^2 at eps = 1/2; the bound is eps^2.
    """
    mod = load_generated("gov_paper")
    res = simulate(PAPER, n_cars, eps=eps, t_max=t_max)
    amplitude = (res.h_max[-1] - res.h_min[-1]) / (2 * eps)
    assert abs(amplitude / mod.AMPLITUDE - 1) < eps**2
    # the branches are asymmetric: the jam side (h_min) lies farther from h_c than the free side
    assert mod.H_C - res.h_min[-1] > res.h_max[-1] - mod.H_C


@pytest.mark.slow
def test_eps_one_eighth_amplitude(runslow):
    """eps = 1/8, N = 128 from the paper's profile (relaxation time ~1e4); shortened in CI."""
    mod = load_generated("gov_paper")
    res = simulate(PAPER, 128, eps=0.125, t_max=60000.0 if runslow else 20000.0)
    amplitude = (res.h_max[-1] - res.h_min[-1]) / (2 * 0.125)
    assert abs(amplitude / mod.AMPLITUDE - 1) < 0.125**2


@pytest.mark.slow
def test_eps_one_sixteenth(runslow, tmp_path):
    """eps = 1/16, N = 256 (the paper's last point; relaxation time ~1.7e5).

    Shortened (CI): from the exact travelling wave the state stays steady for t = 2e4.
    Full (--runslow): the paper's profile at eps = 1/8 converges, and its state rescaled to
    eps = 1/16 (continuation) reaches the travelling wave, as an independent C code found
    by t ~ 1.3e6. Either way the amplitude meets A within eps^2.
    """
    from runtime.traffic.steady import Aligner
    from runtime.traffic.travelling import travelling_wave

    mod = load_generated("gov_paper")
    wave = travelling_wave(mod, 1 / 16, 256)
    if runslow:
        coarse = simulate(PAPER, 128, eps=1 / 8, t_max=2e5, steady=Aligner(travelling_wave(mod, 1 / 8, 128)))
        assert coarse.metadata["converged"]
        path = coarse.save(tmp_path / "eps8.npz")
        res = simulate(PAPER, 256, eps=1 / 16, t_max=2e6, init="continue", init_file=path, steady=Aligner(wave))
        assert res.metadata["converged"]
    else:
        res = simulate(PAPER, 256, eps=1 / 16, t_max=2e4, init="travelling", snapshot_interval=1e3)
        aligner = Aligner(wave)
        assert len(res.snapshots) == 20
        assert max(aligner.align(snap)[1] for snap in res.snapshots) < 1e-5
    amplitude = (res.h_max[-1] - res.h_min[-1]) / (2 / 16)
    assert abs(amplitude / mod.AMPLITUDE - 1) < (1 / 16) ** 2


def test_checkpoint_and_resume_give_the_same_result(tmp_path):
    full = simulate(PAPER, 64, eps=0.25, t_max=3000.0, snapshot_interval=100.0)
    ckpt = tmp_path / "run.ckpt.npz"
    first = simulate(PAPER, 64, eps=0.25, t_max=3000.0, snapshot_interval=100.0, checkpoint=ckpt, checkpoint_interval=1000.0)
    np.testing.assert_array_equal(first.r, full.r)  # checkpointing does not change the run
    # a run interrupted after its second checkpoint continues from it bitwise identically
    from runtime.core.runs import Run
    from runtime.traffic.simulate import STATE_ARRAYS, resume

    run = Run.load(ckpt, STATE_ARRAYS)
    assert run.done == 2000 and run.problem["t_max"] == 3000.0
    resumed = resume(ckpt)
    np.testing.assert_array_equal(resumed.r, full.r)
    np.testing.assert_array_equal(resumed.v, full.v)
    np.testing.assert_array_equal(resumed.h_max, full.h_max)
    np.testing.assert_array_equal(resumed.snapshots, full.snapshots)
    assert resumed.metadata["parameters"] == full.metadata["parameters"]


def test_corrupt_or_foreign_checkpoint_is_refused(tmp_path):
    from runtime.traffic.simulate import resume

    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"\x00garbage")
    with pytest.raises(SimulationError, match="not a usable checkpoint"):
        resume(bad)
    result = simulate(PAPER, 32, eps=0.5, t_max=10.0).save(tmp_path / "result.npz")
    with pytest.raises(SimulationError, match="not a usable checkpoint"):
        resume(result)  # a result file is not a checkpoint

"""Parametric models in the steppers (issue 10): a generated module with PARAMETERS runs at any value
through one compiled stepper per file, the values passed as the float64 ``params`` argument; a module
bound to values (runtime.core.bound.bind) runs like the module derived at those fixed values."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from runtime.core.bound import bind, parameter_values
from runtime.core.loader import load_generated
from runtime.granular.run import NoisySetup, run_noisy
from runtime.granular.stepper import stepper_for as noisy_stepper_for
from runtime.traffic.simulate import simulate
from runtime.traffic.stepper import stepper_for
from runtime.traffic.travelling import travelling_wave
from tests.runtime.core.test_contract import AGAINST_REFERENCE, lint_rendered


def _modules(parametric, name):
    entry = parametric[name]
    family = load_generated(entry["module"])
    return family, bind(family, entry["values"]), load_generated(entry["fixed"])


@pytest.mark.parametrize("name", ["gov_family", pytest.param("granular_family", marks=pytest.mark.full)])
def test_parametric_stepper_is_lint_clean_and_equals_rk4_on_rhs_reference(parametric, name, tmp_path):
    family, bound, _ = _modules(parametric, name)
    run = lint_rendered(family, tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    against = AGAINST_REFERENCE[family.MODEL["family"]]
    assert against(family) < 1e-13  # at the defaults
    assert against(bound) < 1e-13  # at the bound values


def test_one_compiled_stepper_per_generated_file(parametric):
    family, bound, fixed = _modules(parametric, "gov_family")
    other = bind(family, {"f0": 0.3})
    steppers = [stepper_for(m) for m in (family, bound, other)]
    assert steppers[0].compiled is steppers[1].compiled is steppers[2].compiled
    assert [tuple(s.params) for s in steppers] == [(0.5,), (0.6,), (0.3,)]
    assert stepper_for(fixed).params.shape == (0,) and parameter_values(fixed) == ()


# second tier: a stepper compile of its own (the fixed-value file); the default tier checks the bound stepper against
# RK4 on rhs_reference (test_parametric_stepper_is_lint_clean_and_equals_rk4_on_rhs_reference)
@pytest.mark.full
def test_a_bound_module_simulates_like_the_fixed_value_module(parametric):
    """The same initial state, drag and headway: the kernels differ only in how sympy wrote them (p_f0 (1 - t)
    against 0.6 - 0.6 t), so the runs agree to rounding, not bitwise."""
    family, bound, fixed = _modules(parametric, "gov_family")
    assert bound.H_C == pytest.approx(fixed.H_C, rel=1e-14) and bound.A_C == pytest.approx(fixed.A_C, rel=1e-14)
    rng = np.random.default_rng(4)
    state = (rng.uniform(-0.2, 0.2, 32), rng.uniform(-0.05, 0.05, 32))
    runs = [simulate(m, 32, a=fixed.A_C * 0.75, h=fixed.H_C, t_max=200.0, init="state", state=state)
            for m in (bound, fixed, family)]
    for key in ("r", "v", "h_max", "h_min"):
        np.testing.assert_allclose(runs[0][key], runs[1][key], rtol=0, atol=1e-12, err_msg=key)
    assert np.max(np.abs(runs[2].r - runs[1].r)) > 1e-3  # the default f0 = 0.5 is another model
    assert runs[0].metadata["model_parameters"] == {"f0": 0.6} and runs[1].metadata["model_parameters"] == {}
    # from the model's own initial profile (its constants at f0 = 0.6): the same run to rounding as well
    a, b = (simulate(m, 32, eps=0.5, t_max=200.0) for m in (bound, fixed))
    np.testing.assert_allclose(a.r, b.r, rtol=0, atol=1e-12)


def test_a_bound_module_has_the_travelling_wave_of_the_fixed_value_module(parametric):
    family, bound, fixed = _modules(parametric, "gov_family")
    waves = [travelling_wave(m, 0.25, 64) for m in (bound, fixed, family)]
    np.testing.assert_allclose(waves[0].f, waves[1].f, rtol=0, atol=1e-11)
    assert waves[0].v == pytest.approx(waves[1].v, rel=1e-12)
    assert abs(waves[2].v - waves[1].v) > 1e-3  # the plain module runs at its default f0 = 0.5


@pytest.mark.full
def test_a_bound_granular_module_runs_like_the_fixed_value_module(parametric):
    family, bound, fixed = _modules(parametric, "granular_family")
    assert noisy_stepper_for(bound).compiled is noisy_stepper_for(family).compiled
    setup = replace(NoisySetup(N=32, t_max=32.0, X=0.02), mu=0.5)
    a, b = (run_noisy(m, setup, 5) for m in (bound, fixed))
    for key in ("h_final", "v_final", "rho", "x_cm"):
        np.testing.assert_allclose(a[key], b[key], rtol=0, atol=1e-11, err_msg=key)
    assert a.metadata["model_parameters"] == {"s": 1.5} and a.metadata["T"] == pytest.approx(b.metadata["T"], rel=1e-13)


def test_a_checkpointed_run_of_a_bound_module_resumes_at_its_values(parametric, tmp_path):
    from runtime import resume

    _, bound, _ = _modules(parametric, "gov_family")
    full = simulate(bound, 32, eps=0.5, t_max=40.0)
    ck = tmp_path / "ck.npz"
    simulate(bound, 32, eps=0.5, t_max=40.0, checkpoint=ck, checkpoint_interval=20.0)
    resumed = resume(ck)
    np.testing.assert_array_equal(resumed.r, full.r)
    assert resumed.metadata["model_parameters"] == {"f0": 0.6}


def test_binding_a_bound_module_again_binds_its_kernels_at_the_new_values(parametric):
    """bind(bind(mod, f0=0.6), f0=0.7) is bind(mod, f0=0.7): its kernels too, not only its constants and
    PARAMETER_VALUES (the wrappers of the first bind held 0.6 and were kept)."""
    from runtime.core.bound import kernel

    family = load_generated(parametric["gov_family"]["module"])
    twice, once = bind(bind(family, {"f0": 0.6}), {"f0": 0.7}), bind(family, {"f0": 0.7})
    assert parameter_values(twice) == (0.7,) and twice.A_C == once.A_C
    for y in (0.7, 1.5, 3.2):
        assert kernel(twice, "site")(y) == family.site(y, 0.7)
        assert twice.neutral_curve(y) == family.neutral_curve(y, 0.7)
        assert twice.coexistence_curve(y) == once.coexistence_curve(y)


def test_a_plain_parametric_module_runs_everywhere_at_its_defaults(parametric, tmp_path):
    """The entry points that call kernels directly (validate, the phase diagram, the lattice's slow mode) take the
    plain parametric module at its defaults (they raised "not enough arguments" inside numba); bind(mod) binds
    the defaults and leaves a bound module as it is."""
    import json

    from runtime.cli import main as runtime_main
    from runtime.traffic.phase import spinodal_curve
    from runtime.traffic.stability import slow_mode

    family = load_generated(parametric["gov_family"]["module"])
    at_defaults = bind(family)
    assert at_defaults is not family and parameter_values(at_defaults) == (0.5,) and bind(at_defaults) is at_defaults
    assert at_defaults.neutral_curve(1.2) == family.neutral_curve(1.2, 0.5)
    assert spinodal_curve(family, [1.2, 1.7]) == spinodal_curve(at_defaults, [1.2, 1.7])
    assert all(getattr(at_defaults, k) == getattr(family, k) for k in ("H_C", "A_C", "GAMMA_STAR", "AMPLITUDE"))
    assert slow_mode(family, 0.25, 64).rate == slow_mode(at_defaults, 0.25, 64).rate  # Arnoldi from a seeded start
    assert runtime_main(["validate", str(parametric["gov_family"]["module"]), "--quick", "--out", str(tmp_path / "v")]) == 0
    record = json.loads((tmp_path / "v" / "validation.json").read_text())
    assert record["runs"] and not record["skipped"]


@pytest.mark.parametrize("command", ["simulate", "validate", "spectrum", "phase-diagram"])
def test_every_command_that_runs_a_model_takes_set(command):
    """`--set NAME=VALUE` on every command that runs one model (sweep takes grids of values instead)."""
    from runtime.cli import _parser

    required = {"simulate": ["--N", "8", "--eps", "0.5", "--out", "r.npz"], "validate": [],
                "spectrum": ["--out", "s.npz"], "phase-diagram": ["--out", "p"]}[command]
    args = _parser().parse_args([command, "gov_family", *required, "--set", "f0=0.6"])
    assert args.set == ["f0=0.6"]

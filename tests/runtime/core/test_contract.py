"""Every family's stepper through the same checks: the stepper rendered for every shipped module is
lint-clean, and it equals textbook RK4 on the module's plain-Python rhs_reference (the oracle). The
names a module exports (the user's contract and runtime.families.CONTRACT, what the runtime reads)
are held in tests/families/test_family_contract.py."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from runtime.core.bound import kernel, parameter_values
from runtime.core.pcg_lanes import pcg64_lanes
from runtime.core.rk4 import render
from runtime.families import family_of
from tests.conftest import GRANULAR_MODELS, MODELS, load_generated

SHIPPED = (*MODELS, *GRANULAR_MODELS)


def lint_rendered(mod, tmp_path) -> subprocess.CompletedProcess:
    """``ruff check --select F,E9`` on the stepper module rendered for ``mod``."""
    stepper = family_of(mod).stepper
    path = tmp_path / f"stepper_{mod.MODEL['name']}.py"
    path.write_text(render(mod.MODEL["family"], stepper.TEMPLATE, mod, stepper.Stepper.FAMILY_ROWS), encoding="utf-8")
    return subprocess.run([sys.executable, "-m", "ruff", "check", "--isolated", "--no-cache", "--select", "F,E9", str(path)],
                          capture_output=True, text=True)


@pytest.mark.parametrize("name", SHIPPED)
def test_rendered_stepper_is_lint_clean(name, tmp_path):
    run = lint_rendered(load_generated(name), tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr


def _rk4(f, y, dt, steps, noise=None):
    """Classical RK4 on a state vector, f(y, noise) its slope; noise() gives a step's forcing (held for its stages)."""
    for _ in range(steps):
        w = noise() if noise else None
        k1 = f(y, w)
        k2 = f(y + dt / 2 * k1, w)
        k3 = f(y + dt / 2 * k2, w)
        k4 = f(y + dt * k3, w)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return y


def traffic_against_reference(mod, n=12, dt=2.0**-4, steps=5, seed=7) -> float:
    """Max |difference| of (r, v) after a few steps of the compiled stepper and of RK4 on rhs_reference."""
    from runtime.traffic.stepper import stepper_for

    rng = np.random.default_rng(seed)
    r0 = rng.uniform(-0.3, 0.3, n)
    r0 -= r0.mean()
    v0 = rng.uniform(-0.1, 0.1, n)
    a, h = mod.A_C * 0.9, mod.H_C
    reference = kernel(mod, "rhs_reference")

    def f(y, _):
        dr, dv = np.empty(n), np.empty(n)
        reference(y[:n], y[n:], dr, dv, a, h)
        return np.concatenate([dr, dv])

    stepper = stepper_for(mod)
    r, v = r0.copy(), v0.copy()
    hmax, hmin = np.empty(1), np.empty(1)
    assert stepper.advance(r, v, a, h, dt, 1, steps, stepper.workspace(n), hmax, hmin)[:2] == (0, steps)
    assert hmax[0] == h + r.max() and hmin[0] == h + r.min()
    y = _rk4(f, np.concatenate([r0, v0]), dt, steps)
    return float(max(np.max(np.abs(r - y[:n])), np.max(np.abs(v - y[n:]))))


def granular_against_reference(mod, n=11, dt=2.0**-4, steps=32, seed=9, X=0.05) -> float:
    """The same for the noisy stepper: (h, v, X_cm, V_cm), uniform noise from the same PCG64 stream."""
    from runtime.granular.stepper import stepper_for

    rng = np.random.default_rng(seed)
    h0 = mod.H_C + rng.uniform(-0.1, 0.1, n)
    v0 = rng.uniform(-0.05, 0.05, n)
    zeta, temp = mod.ZETA, mod.T_C * 0.9
    reference = kernel(mod, "rhs_reference")

    def f(y, noise):
        dh, dv = np.empty(n), np.empty(n)
        drive = reference(y[:n], y[n:2 * n], noise, dh, dv, zeta, temp)
        return np.concatenate([dh, dv, [y[-1], zeta * (drive - y[-1])]])

    stepper = stepper_for(mod)
    gen = np.random.Generator(np.random.PCG64(seed))
    h, v, state = h0.copy(), v0.copy(), np.array([0.0, 1.0])
    out = (np.empty(2), np.empty(2), np.empty((2, 1), dtype=complex), np.empty(2), np.empty(2))
    status = stepper.advance_steps(h, v, state, zeta, temp, dt, steps, 0, steps // 2, gen, pcg64_lanes(gen), X, False,
                                   False, stepper.workspace(n), np.array([1], dtype=np.int64), 4.0, *out)
    assert status == (0, steps, -1)
    # the stepper sums h in its own order (numpy sums pairwise): equal to rounding
    assert out[4][-1] == state[0] and out[1][-1] == pytest.approx(h.mean(), rel=1e-15)
    twin = np.random.Generator(np.random.PCG64(seed))
    y = _rk4(f, np.concatenate([h0, v0, [0.0, 1.0]]), dt, steps, lambda: twin.uniform(-X, X, size=n))
    return float(max(np.max(np.abs(h - y[:n])), np.max(np.abs(v - y[n:2 * n])), np.max(np.abs(state - y[-2:]))))


AGAINST_REFERENCE = {"traffic": traffic_against_reference, "granular": granular_against_reference}


# one model per family in the default tier (each a compile of its own); every shipped model in the second tier
@pytest.mark.parametrize("name", [n if n in (MODELS[0], GRANULAR_MODELS[0]) else pytest.param(n, marks=pytest.mark.full)
                                  for n in SHIPPED])
def test_stepper_equals_textbook_rk4_on_rhs_reference(name):
    """Operation for operation up to fused multiply-adds (and the vectorised sum of U~): 1e-13."""
    mod = load_generated(name)
    assert parameter_values(mod) == ()
    assert AGAINST_REFERENCE[mod.MODEL["family"]](mod) < 1e-13


def test_a_call_the_compiled_loop_would_run_out_of_bounds_is_refused():
    """The compiled loop checks nothing; the stepper refuses record arrays shorter than the samples a call
    completes (they were written past their end), a small workspace and mismatched state arrays."""
    from runtime.core.errors import UsageError
    from runtime.traffic.stepper import stepper_for

    stepper = stepper_for(load_generated("gov_paper"))
    n, mod = 16, load_generated("gov_paper")
    r, v, work = np.zeros(n), np.zeros(n), stepper.workspace(n)
    short, full = np.zeros(2), np.zeros(4)
    args = (mod.A_C * 0.75, mod.H_C, 2.0**-4)
    with pytest.raises(UsageError, match="h_max has 2 samples"):
        stepper.advance_steps(r, v, *args, 20, 0, 5, work, short, full)
    with pytest.raises(UsageError, match="workspace"):
        stepper.advance_steps(r, v, *args, 20, 0, 5, stepper.workspace(n // 2), full, full)
    with pytest.raises(UsageError, match="float64"):
        stepper.advance_steps(r, np.zeros(n + 1), *args, 20, 0, 5, work, full, full)
    assert stepper.advance_steps(r, v, *args, 20, 0, 5, work, full, full) == (0, 20, -1)
    assert stepper.advance_steps(r, v, *args, 3, 18, 5, work, full, full) == (0, 3, -1)  # ends in sample 4: 4 suffice


def test_loader_sees_a_generated_file_changed_since_this_process_loaded_it(tmp_path):
    """A module already in sys.modules is not the file any more once the file changes on disk: load_generated
    checks the file again (an edit is refused; a new derivation is imported anew), so an in-process resume or a
    notebook never runs the old code under the new file's name."""
    import shutil

    from runtime.core.errors import UsageError
    from runtime.core.loader import generated_sha256
    from runtime.core.loader import load_generated as load_path
    from tests.conftest import ROOT

    copy = tmp_path / "gov_paper.py"
    shutil.copy(ROOT / "generated" / "gov_paper.py", copy)
    first = load_path(copy)
    assert load_path(copy) is first
    copy.write_text(copy.read_text().replace("return t0 + 0.96402758007581688", "return t0 + 0.97402758007581688", 1))
    with pytest.raises(UsageError, match="changed after derive wrote it"):
        load_path(copy)
    shutil.copy(ROOT / "generated" / "gov_paper.py", copy)
    assert generated_sha256(load_path(copy)) == generated_sha256(first)

"""The law stepper (runtime/law/stepper.py.in in the RK4 ring skeleton) against independent references.

* The paper's model written as a law, F = a (U(h) V(h_back) - v), through the law stepper (positions in
  the co-moving frame) and gov_paper through the traffic stepper (headway deviations): the same model,
  the same RK4, two state maps: the headway extremes agree to round-off over hundreds of time units.
* The IDM on a small ring against scipy's solve_ivp (DOP853 at tight tolerances) on the IDM written out
  in the test: RK4's error shrinks as dt^4.
* Chunked calls continue a run bitwise; the rendered stepper passes pyflakes.
"""

from __future__ import annotations

import itertools
import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from runtime import bind, load_generated
from runtime.core.bound import kernel, parameter_values
from runtime.core.rk4 import render
from runtime.law import stepper as law_stepper
from runtime.law.simulate import simulate as simulate_law
from runtime.traffic.simulate import simulate as simulate_traffic
from tests.conftest import ROOT
from tests.support.laws import gov_law, idm, idm_acceleration


@pytest.mark.parametrize(("eps", "n_cars", "t_max"), [(0.5, 32, 300.0), (0.25, 64, 1500.0)])  # the paper's pairs
def test_uv_law_reproduces_the_traffic_stepper_of_gov_paper(eps, n_cars, t_max):
    gov, law = load_generated("gov_paper"), gov_law()
    rng = np.random.default_rng(3)
    r0 = 0.01 * rng.standard_normal(n_cars)
    r0 -= r0.mean()
    traffic = simulate_traffic(gov, n_cars, eps=eps, t_max=t_max, init="state", state=(r0, np.zeros(n_cars)))
    at = bind(law, {law.CONTROL: law.CONTROL_C * (1 - eps**2)})
    u0 = float(kernel(at, "equilibrium_speed")(law.H_C))
    # the traffic lattice moves only headways; the law starts every car at the uniform flow's speed (dr/dt = 0)
    ours = simulate_law(law, n_cars, eps=eps, t_max=t_max, init="state", state=(law.H_C + r0, np.full(n_cars, u0)))
    assert traffic.metadata["parameters"]["a"] == ours.metadata["model_parameters"]["a"]
    assert traffic.h_max[-1] - traffic.h_min[-1] > 5 * (r0.max() - r0.min())  # a jam grew: a non-trivial run
    np.testing.assert_allclose(ours.h_max, traffic.h_max, rtol=0, atol=1e-13)
    np.testing.assert_allclose(ours.h_min, traffic.h_min, rtol=0, atol=1e-13)
    np.testing.assert_allclose(ours.headway, law.H_C + traffic.r, rtol=0, atol=1e-13)


def _idm_rhs(values: dict, n_cars: int, length: float):
    """dy/dt of the IDM ring in plain positions and speeds, y = (x_0 .. x_(N-1), v_0 .. v_(N-1))."""

    def rhs(t, y):
        x, v = y[:n_cars], y[n_cars:]
        gap = np.roll(x, -1) - x
        gap[-1] += length
        return np.concatenate([v, idm_acceleration(gap, np.roll(v, -1) - v, v, *(values[k] for k in ("a", "b", "v0", "T", "s0", "l")))])

    return rhs


def test_idm_stepper_against_solve_ivp():
    mod = bind(idm(), {"a": 0.73})
    values = dict(zip(mod.PARAMETERS, parameter_values(mod), strict=True))
    n_cars, h, t_max = 7, 20.0, 40.0
    rng = np.random.default_rng(11)
    gaps = h + rng.uniform(-3.0, 3.0, n_cars)
    gaps += h - gaps.mean()
    speeds = float(kernel(mod, "equilibrium_speed")(h)) + rng.uniform(-1.0, 1.0, n_cars)
    x0 = np.concatenate([[0.0], np.cumsum(gaps[:-1])])
    ref = solve_ivp(_idm_rhs(values, n_cars, n_cars * h), (0.0, t_max), np.concatenate([x0, speeds]), method="DOP853",
                    rtol=1e-13, atol=1e-11)
    assert ref.success
    x_ref, v_ref = ref.y[:n_cars, -1], ref.y[n_cars:, -1]
    gap_ref = np.roll(x_ref, -1) - x_ref
    gap_ref[-1] += n_cars * h
    errors = []
    for dt in (1 / 8, 1 / 16, 1 / 32):
        res = simulate_law(mod, n_cars, h=h, dt=dt, t_max=t_max, init="state", state=(gaps, speeds))
        errors.append(max(np.abs(res.headway - gap_ref).max(), np.abs(res.v - v_ref).max()))
    assert errors[-1] < 1e-7
    for coarse, fine in itertools.pairwise(errors):
        assert 12 < coarse / fine < 20  # fourth order: 2^4 = 16 per halving of dt


def test_chunked_calls_continue_a_run_bitwise():
    mod = bind(idm(), {"a": 0.73})
    stepper = law_stepper.stepper_for(mod)
    h = 25.0
    u0 = float(kernel(mod, "equilibrium_speed")(h))
    rng = np.random.default_rng(2)
    x0 = 0.5 * rng.standard_normal(40)
    x0 -= x0.mean()

    def run(chunks):
        x, w = x0.copy(), np.zeros(40)
        records = [np.empty(10) for _ in range(3)]
        work = law_stepper.new_workspace(40)
        noise = np.random.default_rng(9)
        first = 0
        for steps in chunks:
            status = stepper.advance_steps(x, w, h, u0, mod.H_MIN, 1 / 16, steps, first, 16, work, *records, noise, 0.01)
            assert status[0] == 0
            first += steps
        return x, w, records

    whole, split = run([160]), run([37, 50, 73])
    assert all(np.array_equal(a, b) for a, b in zip(whole[:2], split[:2], strict=True))
    assert all(np.array_equal(a, b) for a, b in zip(whole[2], split[2], strict=True))


@pytest.mark.parametrize("which", ["idm", "gov_law"])
def test_rendered_law_stepper_passes_pyflakes(tmp_path, which):
    mod = idm() if which == "idm" else gov_law()
    path = tmp_path / "stepper.py"
    stepper = law_stepper.Stepper
    path.write_text(render("law", law_stepper.TEMPLATE, mod, stepper.FAMILY_ROWS, stepper.family_fields(mod)),
                    encoding="utf-8")
    out = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--isolated", "--select", "F,E9", str(path)],
                         cwd=ROOT, capture_output=True, text=True, check=False)
    assert out.returncode == 0, out.stdout + out.stderr


def test_law_stepper_refuses_another_family():
    with pytest.raises(ValueError, match="a traffic model, not a law"):
        law_stepper.stepper_for("gov_paper")



def test_uses_back_reads_f_from_the_module():
    """The IDM's F has no h_back (the stepper skips the copy of the positions behind); a module that does not
    record F (the gov_law fixture, which reads h_back) gets the copy; a word containing h_back is not h_back."""
    assert law_stepper.uses_back(idm()) is False
    assert law_stepper.uses_back(gov_law()) is True

    def law(text: str) -> SimpleNamespace:
        return SimpleNamespace(MODEL={"functions": {"F": text}})

    assert law_stepper.uses_back(law("a*(U(h)*V(h_back) - v)")) is True
    assert law_stepper.uses_back(law("a*(U(h) - v) + my_h_back_gain")) is False


def test_law_stepper_refuses_a_workspace_without_the_ghost_column():
    stepper = law_stepper.stepper_for(bind(idm(), {"a": 0.73}))
    x, w = np.zeros(16), np.zeros(16)
    records = [np.empty(1) for _ in range(3)]
    too_small = law_stepper.aligned_rows(law_stepper.WORK_ROWS, 16)  # 16 columns: no room for car 0's copy
    assert too_small.shape[1] == 16
    rows = law_stepper.WORK_ROWS
    with pytest.raises(ValueError, match=rf"workspace of shape \({rows}, 16\): need at least \({rows}, 17\)"):
        stepper.advance_steps(x, w, 25.0, 10.0, 5.0, 1 / 16, 4, 0, 16, too_small, *records)
    assert stepper.workspace(16).shape[1] >= 17 and law_stepper.new_workspace(16).shape[1] >= 17


def test_traffic_simulate_refuses_a_law():
    mod = idm()
    with pytest.raises(ValueError, match=rf"{mod.MODEL['name']} is a law model: runtime.traffic integrates eq. rOV2 only"):
        simulate_traffic(mod, 16, h=25.0, t_max=1.0)


def test_law_stepper_refuses_noise_without_a_generator():
    stepper = law_stepper.stepper_for(bind(idm(), {"a": 0.73}))
    x, w = np.zeros(16), np.zeros(16)
    records = [np.empty(1) for _ in range(3)]
    with pytest.raises(ValueError, match=r"noise amplitude 0.1 needs a numpy Generator rng"):
        stepper.advance_steps(x, w, 25.0, 10.0, 5.0, 1 / 16, 4, 0, 16, stepper.workspace(16), *records, None, 0.1)

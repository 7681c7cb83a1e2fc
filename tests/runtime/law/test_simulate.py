"""The law runtime (issue 19 item 5): any law at any mean headway, jams, collisions, noise, refusals.

The IDM ring of Wilson & Ward 2011 (a = 0.73, 100 cars) jams inside the string-unstable band and relaxes
to uniform flow outside it; the headways are chosen from the module's own string_unstable and
growth_rate, not hard-coded. A collision stops the run naming the car and the time.
"""

from __future__ import annotations

import json
from types import ModuleType

import numpy as np
import pytest

import runtime
from runtime import SimulationError, UsageError, bind, load_generated
from runtime.core.bound import kernel, parameter_values
from runtime.law.simulate import simulate
from tests.conftest import ROOT
from tests.support.laws import WILSON_WARD, gov_law, idm

N_CARS = 100
HEADWAYS = np.linspace(6.0, 120.0, 229)  # a grid over which the band is located (not the band itself)
THETAS = np.linspace(2 * np.pi / N_CARS, np.pi, 50)  # the ring's modes


@pytest.fixture(scope="module")
def ring():
    return bind(idm(), {"a": 0.73})


def band(mod: ModuleType) -> tuple[float, float, float]:
    """(lowest, highest string-unstable headway on the grid, the headway of the fastest growth)."""
    unstable = kernel(mod, "string_unstable")
    rate = kernel(mod, "growth_rate")
    inside = [h for h in HEADWAYS if unstable(h)]
    assert inside and len(inside) < len(HEADWAYS), "the IDM at a = 0.73 has a bounded string-unstable band"
    fastest = max(inside, key=lambda h: max(rate(t, h) for t in THETAS))
    return inside[0], inside[-1], fastest


def test_module_is_wilson_ward_idm(ring):
    assert parameter_values(ring) == tuple(WILSON_WARD[k] for k in ring.PARAMETERS)
    assert ring.CONTROL == "a" and ring.H_MIN == WILSON_WARD["l"]


def test_idm_ring_jams_inside_the_unstable_band(ring):
    low, high, h = band(ring)
    assert low < h < high
    res = runtime.simulate(ring, N_CARS, h=float(h), t_max=4000.0, init="perturbed", seed=1)
    u0 = float(kernel(ring, "equilibrium_speed")(h))
    start, end = res.h_max[0] - res.h_min[0], res.h_max[-1] - res.h_min[-1]
    assert end > 100 * start and end > 0.5 * h  # the perturbation (1e-3 h) grew into a jam
    assert res.v.min() < 0.5 * u0 < u0 < res.v.max()  # stopped-and-go: slow cars in the jam, fast ones out of it
    assert res.h_min.min() > ring.H_MIN  # no collision
    # the jam is a steady pattern by the end: its extremes move by little over the last tenth of the run
    tail = slice(-400, None)
    assert np.ptp(res.h_max[tail]) < 0.05 * end and np.ptp(res.h_min[tail]) < 0.05 * end


def test_the_issue_call_jams_the_idm_at_h_25():
    """simulate(bind(mod, {"a": 0.73}), 100, h=25.0, t_max=4000.0, init="perturbed", seed=1), as issue 19 writes
    it: h = 25 m is inside the module's own string-unstable band, and the headway extremes per sample show
    the jam forming from the 1e-3 h perturbation."""
    mod = bind(idm(), {"a": 0.73})
    assert kernel(mod, "string_unstable")(25.0)
    res = runtime.simulate(mod, 100, h=25.0, t_max=4000.0, init="perturbed", seed=1)
    assert res.t.shape == res.h_max.shape == res.h_min.shape == (4000,) and res.t[-1] == 4000.0
    assert np.all(res.h_min <= 25.0) and np.all(res.h_max >= 25.0)
    assert res.h_max[0] - res.h_min[0] < 0.1 * 25.0 < 0.5 * 25.0 < res.h_max[-1] - res.h_min[-1]
    assert res.h_min.min() > mod.H_MIN and res.metadata["seed"] == 1


def test_idm_ring_relaxes_outside_the_band(ring):
    """Above the band (below it the IDM has no uniform flow with a positive speed)."""
    low, high, _ = band(ring)
    assert not np.isfinite(kernel(ring, "equilibrium_speed")(ring.H_MIN + 0.5 * (low - ring.H_MIN)))
    h = float(high * 1.25)
    assert not kernel(ring, "string_unstable")(h)
    assert max(kernel(ring, "growth_rate")(t, h) for t in THETAS) < 0
    res = simulate(ring, N_CARS, h=h, t_max=4000.0, init="perturbed", seed=1)
    start, end = res.h_max[0] - res.h_min[0], res.h_max[-1] - res.h_min[-1]
    assert end < 1e-3 * start  # back to uniform flow
    assert abs(res.v_mean[-1] - float(kernel(ring, "equilibrium_speed")(h))) < 1e-9 * max(1.0, res.v_mean[-1])


def test_result_records_model_parameters_seed_and_version(ring):
    res = runtime.simulate(ring, 10, h=30.0, t_max=5.0, init="perturbed", seed=7)
    meta = res.metadata
    assert meta["family"] == "law" and meta["model"] == ring.MODEL["name"] and meta["seed"] == 7
    assert meta["model_parameters"] == dict(zip(ring.PARAMETERS, parameter_values(ring), strict=True))
    assert meta["runtime_version"] == runtime.__version__ and meta["generated_sha256"]
    assert meta["parameters"]["h"] == 30.0 and meta["parameters"]["N"] == 10
    assert res.t.shape == res.h_max.shape == res.h_min.shape == (5,)
    assert np.all(res.h_min <= 30.0) and np.all(res.h_max >= 30.0)
    np.testing.assert_allclose(res.headway.mean(), 30.0, rtol=1e-12)
    again = runtime.simulate(ring, 10, h=30.0, t_max=5.0, init="perturbed", seed=7)
    assert np.array_equal(again.h_max, res.h_max) and np.array_equal(again.x, res.x)


def test_uniform_flow_stays_exactly_uniform(ring):
    """Every car does the same arithmetic, so the headways stay exactly h; the speed is V_e(h) up to the
    round-off of F(h, 0, V_e) (the stepper's kernel may fuse multiply-adds that V_e's root finder did not)."""
    res = simulate(ring, 12, h=40.0, t_max=20.0, init="uniform", seed=0)
    assert np.all(res.h_max == 40.0) and np.all(res.h_min == 40.0)
    assert np.all(res.v == res.v[0])
    assert abs(res.v[0] - float(kernel(ring, "equilibrium_speed")(40.0))) < 1e-12


def test_eps_runs_the_critical_point():
    gov = gov_law()
    eps = 0.5
    res = simulate(gov, 16, eps=eps, t_max=4.0, seed=1)
    meta = res.metadata
    assert meta["parameters"]["h"] == gov.H_C
    assert meta["model_parameters"][gov.CONTROL] == pytest.approx(gov.CONTROL_C * (1 - eps**2), rel=1e-15)


# --------------------------------------------------------------------------------------------------------- collision


def test_collision_stops_the_run_naming_car_and_time():
    gov = bind(gov_law(), {"a": 0.6})  # the OV model well below a_c: the jam's headways go negative
    with pytest.raises(SimulationError) as info:
        simulate(gov, 50, h=gov.H_C, t_max=500.0, init="perturbed", seed=1)
    message = str(info.value)
    assert "\n" not in message and message.startswith("law_gov_fixture: collision at t = ")
    car = int(message.split(": car ")[1].split()[0])
    assert 0 <= car < 50 and f"from car {(car + 1) % 50} ahead" in message
    t = float(message.split("collision at t = ")[1].split()[0])
    assert 0 < t < 500
    # the run up to just before that time is healthy, and its smallest headway was positive throughout
    before = simulate(gov, 50, h=gov.H_C, t_max=float(np.floor(t)), init="perturbed", seed=1)
    assert before.h_min.min() > 0


def test_collision_at_the_laws_minimum_headway(ring):
    gaps = np.full(10, 25.0)
    gaps[3], gaps[4] = ring.H_MIN + 0.2, 50.0 - ring.H_MIN - 0.2
    speeds = np.full(10, 10.0)
    speeds[3] = 30.0  # closing at 20 m/s from 0.2 m: no braking of the law avoids it within a step
    with pytest.raises(SimulationError, match=r"collision at t = 0.0625 \(step 1\): car \d+ .*at or below the law's "
                                              r"minimum 5"):
        simulate(ring, 10, h=25.0, t_max=10.0, init="state", state=(gaps, speeds))


# ------------------------------------------------------------------------------------------------------------- noise


@pytest.mark.parametrize("kind", ["uniform", "gaussian"])
def test_noise_is_seeded(ring, kind):
    def run(seed):
        return simulate(ring, 20, h=40.0, t_max=30.0, init="uniform", seed=seed, noise=0.05, noise_kind=kind)

    first, again, other = run(3), run(3), run(4)
    assert np.array_equal(first.x, again.x) and np.array_equal(first.h_max, again.h_max)
    assert not np.array_equal(first.x, other.x)
    assert first.h_max[-1] > 40.0 > first.h_min[-1]  # the noise moved the uniform flow
    assert first.metadata["parameters"]["noise"] == 0.05 and first.metadata["parameters"]["noise_kind"] == kind


def test_noise_kinds_differ_and_scale(ring):
    def spread(kind, amplitude):
        res = simulate(ring, 20, h=60.0, t_max=30.0, init="uniform", seed=5, noise=amplitude, noise_kind=kind)
        return float(np.std(res.headway - 60.0))

    # a linear response outside the band: the headway spread is proportional to the noise amplitude
    assert spread("uniform", 0.02) == pytest.approx(2 * spread("uniform", 0.01), rel=1e-3)
    assert spread("uniform", 0.01) != spread("gaussian", 0.01)


# ---------------------------------------------------------------------------------------------------------- refusals


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"h": 25.0, "init_file": "x.npz"}, "takes no init_file \\(options of the traffic family's simulate\\)"),
    # a typo was called an option of the traffic family's simulate
    ({"h": 25.0, "sede": 1}, r"takes no option sede \(did you mean seed\?\); its options: eps, h, dt, t_max"),
    # Python's TypeError further on (h) or taken as 10 (t_max)
    ({"h": "25"}, "the mean headway h must be a number, got '25'"),
    ({"h": 25.0, "t_max": "10"}, "t_max must be a number, got '10'"),
    ({"h": 25.0, "a": 1.0}, "a law takes no drag a"),
    ({}, "give the mean headway h"),
    ({"h": 25.0, "init": "paper"}, "unknown init 'paper'"),
    ({"h": 25.0, "noise_kind": "pink"}, "unknown noise kind 'pink'"),
    ({"h": 5.0}, "must exceed the law's minimum headway 5"),
    ({"h": 25.0, "dt": 10.0, "sample_interval": 10.0}, "beyond RK4's stability limit"),
    ({"h": 25.0, "seed": -1}, "seed"),
    ({"h": 25.0, "noise": -0.1}, "noise"),
    ({"h": 25.0, "perturbation": 0.0}, "perturbation"),
    # displacements of 30 m at h = 25 put cars out of order: it was "a collision at t = 0.0625 (step 1)"
    ({"h": 25.0, "perturbation": 30.0, "seed": 1}, r"init 'perturbed': displacements of standard deviation 30 put car "
                                                   r"\d+ at headway -?[\d.]+ from car \d+ ahead, at or below the law's "
                                                   r"minimum 5, before the first step"),
    ({"h": 25.0, "t_max": 2.5}, "t_max"),
])
def test_refusals_name_model_and_parameter(ring, kwargs, match):
    with pytest.raises(SimulationError, match=match) as info:
        simulate(ring, 10, **kwargs)
    assert str(info.value).startswith(ring.MODEL["name"]) and "\n" not in str(info.value)


def test_eps_refused_for_a_law_without_a_critical_point():
    """The generalized force model has none (its CONTROL_C and H_C are nan, CRITICAL_REASON says why)."""
    gfm = load_generated("gfm")
    assert not np.isfinite(gfm.CONTROL_C)
    with pytest.raises(SimulationError, match=r"^gfm: eps needs the law's critical point, and the law has none \(") as info:
        simulate(gfm, 10, eps=0.5, t_max=1.0)
    assert gfm.CRITICAL_REASON in str(info.value) and "\n" not in str(info.value)


def test_eps_runs_the_idm_at_its_critical_point(ring):
    if not np.isfinite(getattr(ring, "CONTROL_C", np.nan)):
        pytest.skip("the IDM fixture has no critical point (generated/idm.py has)")
    res = simulate(ring, 20, eps=0.5, t_max=4.0, seed=1)
    assert res.metadata["parameters"]["h"] == ring.H_C
    assert res.metadata["model_parameters"]["a"] == pytest.approx(ring.CONTROL_C * 0.75, rel=1e-15)


@pytest.mark.parametrize("n_cars", [2, True, 10.0])
def test_refuses_a_ring_without_enough_cars(ring, n_cars):
    with pytest.raises(SimulationError, match=r"N = .*: need an integer >= 3"):
        simulate(ring, n_cars, h=25.0)


@pytest.mark.parametrize("eps", [1.0, -0.1])
def test_refuses_eps_outside_the_unit_interval(eps):
    with pytest.raises(SimulationError, match=r"eps must lie in \[0, 1\)"):
        simulate(gov_law(), 10, eps=eps)


def test_refuses_a_headway_without_equilibrium(ring):
    low = band(ring)[0]
    h = float(ring.H_MIN + 0.5 * (low - ring.H_MIN))  # the IDM below s0 + l: F(h, 0, 0) < 0, no flow moves forward
    with pytest.raises(SimulationError, match=f"no equilibrium speed at h = {h:g}"):
        simulate(ring, 10, h=h)


def test_refuses_a_speed_that_is_not_an_equilibrium(ring):
    broken = ModuleType(ring.__name__)
    broken.__dict__.update(vars(ring))
    broken.equilibrium_speed = lambda h: 1.0  # a wrong V_e: the stepper's frame would not be a rest point
    with pytest.raises(SimulationError, match=r"V_e\(h = 25\) = 1 is not an equilibrium of the law"):
        simulate(broken, 10, h=25.0)


@pytest.mark.parametrize(("state", "match"), [
    (None, r"needs state = \(headways, speeds\)"),
    ((np.full(9, 25.0), np.full(9, 10.0)), r"needs state = \(headways, speeds\)"),
    ((np.full(10, np.nan), np.full(10, 10.0)), "non-finite"),
    ((np.full(10, 26.0), np.full(10, 10.0)), "mean headway 26"),
    ((np.r_[5.0, np.full(9, 25.0 + 20.0 / 9)], np.full(10, 10.0)), "car 0 has headway 5, at or below"),
])
def test_refuses_a_bad_state(ring, state, match):
    with pytest.raises(SimulationError, match=match):
        simulate(ring, 10, h=25.0, init="state", state=state)


def test_refuses_a_model_of_another_family():
    with pytest.raises(UsageError, match="a traffic model, not a law"):
        simulate("gov_paper", 10, h=2.0)


@pytest.mark.parametrize(("values", "match"), [({"a": -1.0}, r"parameter a = -1 must be positive"),
                                               ({"T": 0.0}, r"parameter T = 0 must be positive"),
                                               # float()'s own errors, naming neither model nor parameter
                                               ({"a": "x"}, r"parameter a = 'x' is not a number"),
                                               ({"a": None}, r"parameter a = None is not a number"),
                                               ({"a": np.True_}, r"parameter a = (np\.)?True_? is not a number"),
                                               # it said "must be positive"
                                               ({"a": float("nan")}, r"parameter a = nan must be a finite number")])
def test_a_value_against_the_declared_sign_is_refused(values, match):
    """The IDM's symbols are declared positive (models/idm.py): bind and the command line's --set refuse a value
    against the sign in one line naming the model and the parameter, before anything is computed."""
    mod = idm()
    assert mod.PARAMETER_SIGNS == dict.fromkeys(mod.PARAMETERS, "positive")
    with pytest.raises(UsageError, match=match) as info:
        bind(mod, values)
    assert str(info.value).startswith("idm: ") and "\n" not in str(info.value)
    (name, _), = values.items()
    assert bind(mod, {name: 1.0}).MODEL["parameters"][name] == 1.0  # the same parameter at a positive value runs


def test_the_command_line_refuses_a_value_against_the_declared_sign(tmp_path):
    from tests.cli.commands import main_in_process

    out = tmp_path / "never.npz"
    run = main_in_process(["-m", "runtime", "simulate", str(idm().__file__), "--h", "25", "--set", "a=-1",
                           "--N", "20", "--out", str(out)], tmp_path)
    err = run.stderr.strip()
    assert run.returncode == 2 and len(err.splitlines()) == 1 and "idm: parameter a = -1 must be positive" in err, err
    assert not out.exists()


def test_the_issues_command_line_runs_with_its_defaults(tmp_path):
    """`python -m runtime simulate MODEL --h 25 --set a=0.73 --init perturbed` as issue 19 writes it: 100 cars,
    t = 1000, the result in MODEL.npz in the working folder, the same run as the Python call with those values."""
    from tests.cli.commands import main_in_process

    run = main_in_process(["-m", "runtime", "simulate", str(idm().__file__), "--h", "25", "--set", "a=0.73",
                           "--init", "perturbed"], tmp_path)
    assert run.returncode == 0, run.stderr
    with np.load(tmp_path / "idm.npz", allow_pickle=False) as data:
        h_max, meta = data["h_max"], json.loads(str(data["metadata"]))
    assert meta["parameters"]["N"] == 100 and meta["parameters"]["t_max"] == 1000.0 and meta["model_parameters"]["a"] == 0.73
    ref = simulate(bind(idm(), {"a": 0.73}), 100, h=25.0, t_max=1000.0, init="perturbed", seed=meta["seed"])
    assert np.array_equal(ref.h_max, h_max)


def test_cars_that_drive_backwards_are_recorded_and_named(tmp_path, capsys):
    """The IDM at a = 0.3 and h = 7.05 (just above s0 + l): cars reverse (its known artefact far from equilibrium),
    and the run ended with exit 0 and no word of it. v_min is each sample's lowest speed (the last one is the final
    state's); the metadata and the command line's line say when a speed first went below zero."""
    from runtime.cli import main

    mod = bind(idm(), {"a": 0.3})
    res = simulate(mod, 100, h=7.05, t_max=600.0, seed=1)
    assert res.v_min[-1] == res.v.min() and res.v_mean[-1] == pytest.approx(res.v.mean(), rel=1e-12)
    assert np.all(res.v_min <= res.v_mean)
    back = res.metadata["reversing"]
    first = int(np.flatnonzero(res.v_min < 0)[0])
    assert back["first_t"] == res.t[first] and back["v_min"] == res.v_min.min() < 0
    assert simulate(bind(idm(), {"a": 0.73}), 100, h=25.0, t_max=100.0, seed=1).metadata["reversing"] is None
    out = tmp_path / "r.npz"
    assert main(["simulate", str(idm().__file__), "--h", "7.05", "--set", "a=0.3", "--t-max", "600", "--seed", "1",
                 "--out", str(out)]) == 0
    line = capsys.readouterr().out
    assert f"note: cars drove backwards (speed down to {back['v_min']:.4g} from t = {back['first_t']:g}" in line


def test_a_checkpoint_without_the_lowest_speeds_resumes(tmp_path):
    """A checkpoint of a runtime before v_min was recorded resumes: v_min is nan for its samples, then recorded (the
    run's last periodic checkpoint, at t = 10 of 20, stands for one)."""
    import json

    from runtime import resume

    ck, ring = tmp_path / "ck.npz", bind(idm(), {"a": 0.73})
    whole = simulate(ring, 40, h=25.0, t_max=20.0, seed=3, checkpoint=ck, checkpoint_interval=10.0)
    with np.load(ck) as data:
        old = {k: data[k] for k in data.files if k != "v_min"}
    np.savez(ck, **old)
    done = json.loads(str(old["metadata"]))["done"]
    res = resume(ck)
    assert done == 10 and np.all(np.isnan(res.v_min[:done])) and np.array_equal(res.v_min[done:], whole.v_min[done:])
    assert np.array_equal(res.h_max, whole.h_max) and np.array_equal(res.v, whole.v)


def test_eps_at_values_without_a_critical_point_says_so():
    """OVRV at b = 5 > V'(h_c) is string stable for every a (a_n = 2 (V' - b) < 0): simulate --eps quoted the default
    module's reason, which describes its mKdV point."""
    bound = bind(load_generated(ROOT / "generated" / "ovrv.py"), {"b": 5.0})
    with pytest.raises(SimulationError, match=r"the law has none \(no critical point at b = 5 \(constants\(\) finds"):
        simulate(bound, 50, eps=0.1, t_max=10.0)


def test_eps_and_a_set_control_are_refused_together():
    """--eps 0.1 --set a=0.5 ran at eps's a = 1.31756, the --set dropped without a word; --set twice took the last."""
    from runtime.core.bound import parse_settings

    with pytest.raises(SimulationError, match=r"^idm: eps sets the control a .* bound at a = 0.5: give one of eps"):
        simulate(bind(idm(), {"a": 0.5}), 50, eps=0.1, t_max=10.0)
    assert simulate(bind(idm(), {"b": 2.0}), 50, eps=0.1, t_max=10.0).metadata["model_parameters"]["b"] == 2.0
    with pytest.raises(UsageError, match=r"^idm: --set a is given twice; give each parameter one value"):
        parse_settings(idm(), ["a=1", "a=2"])


GIPPS_PLAIN = '''from sympy import symbols, sqrt
h, dv, v = symbols("h dv v", real=True)
tau, b, T, l = symbols("tau b T l", positive=True)
V_s = -b * T + sqrt(b**2 * T**2 + (v + dv)**2 + 2 * b * (h - l))
F = (V_s - v) / tau
parameters = {tau: 1.0, b: 3.0, T: 1.0, l: 6.5}
control = tau
'''


@pytest.mark.full  # two runs at two steps; the default tier has the same law's collision at its car length (below)
def test_a_stop_outside_the_laws_domain_is_not_called_numerical(tmp_path):
    """Gipps' safe speed at tau = 3: cars close in below l = 6.5 m and V_s takes the square root of a negative number;
    a quarter of the step stops at the same time. It was "a numerical instability: try a smaller dt"."""
    from tests.support.laws import derived

    mod = bind(derived(tmp_path, "gipps_plain", GIPPS_PLAIN), {"tau": 3.0})
    stops = []
    for dt in (2.0**-4, 2.0**-6):
        with pytest.raises(SimulationError, match=r"has a non-finite value; the ring's smallest finite headway then is "
                                                  r"([\d.]+) \(car \d+\): F is not finite there \(outside the law's "
                                                  r"domain.*\) or RK4 is unstable") as info:
            simulate(mod, 50, h=20.0, t_max=300.0, seed=1, dt=dt)
        stops.append(float(str(info.value).split("stopped at t = ")[1].split()[0]))
        assert float(str(info.value).split("headway then is ")[1].split()[0]) < 6.5
    assert stops[0] == pytest.approx(stops[1], abs=0.5)  # the law's, not the step's


def test_a_declared_car_length_makes_the_overlap_a_collision(tmp_path):
    """The same Gipps run with h_min = l in its model file: H_MIN = l (6.5 m; it follows l in constants() and bind),
    and the run stops when a headway reaches it, as a collision naming the car and the time, before any square root
    of a negative number."""
    from tests.support.laws import derived

    plain = derived(tmp_path, "gipps_car_length", GIPPS_PLAIN + "h_min = l\n")
    assert plain.H_MIN == 6.5 and plain.constants(l=8.0)["H_MIN"] == 8.0 and bind(plain, {"l": 8.0}).H_MIN == 8.0
    with pytest.raises(SimulationError, match=r"^gipps_car_length: collision at t = [\d.]+ \(step \d+\): car \d+ is at "
                                              r"headway 6\.[0-4]\d* from car \d+ ahead, at or below the law's minimum 6\.5"):
        simulate(bind(plain, {"tau": 3.0}), 50, h=20.0, t_max=300.0, seed=1)


def test_the_reversing_share_counts_the_recorded_samples_only():
    """A resumed checkpoint of an older runtime has no v_min for its first samples: the share is of those recorded."""
    from runtime.law.simulate import _reversing

    back = _reversing(np.array([np.nan, np.nan, -1.0, 1.0]), 2.0)
    assert back == {"first_t": 6.0, "v_min": -1.0, "fraction_of_samples": 0.5, "samples_recorded": 2, "samples": 4}
    assert _reversing(np.array([np.nan, 0.0, 1.0]), 1.0) is None

"""The exact jams of a law on a fixed ring (runtime.law.jams.jam_branch), held against independent references:

* the lattice residual (Newton's, recomputed here from the module's ``acceleration`` kernel through
  runtime.law.lattice.LawRing, not from the solver's own record);
* the ring's linear theory: as a -> a_H the jam's peak-to-peak amplitude vanishes like sqrt(a_H - a) (a Hopf
  bifurcation on the ring: amplitude^2 linear in a) and its speed tends to the mode's phase speed Im lambda / theta,
  lambda from the generated ``linear_coefficients`` (independent of the lattice);
* the KdV soliton: at the critical headway on N = 40 / eps cars the branch, started from ring mode 1's sinusoid
  at a_H, reaches at a = a_c (1 - eps^2) the wave Newton finds from the KdV soliton of derive's reduction
  (tests/runtime/law/test_kdv_lattice.py: that wave's dip / eps^2 tends to the soliton's amplitude as eps -> 0);
* the law stepper: a long RK4 run of the IDM (runtime.simulate, init="perturbed", seed=1) on the same ring at a
  control value where only ring mode 1 is unstable (between the Hopf points of modes 2 and 1) ends on the jam:
  its headway extremes meet the wave's (measured 5e-4 m at a = 1.30, N = 100, h = 25 m, after 4e5 s).
"""

from __future__ import annotations

import itertools
import math
import re

import numpy as np
import pytest

import runtime
from runtime.core.bound import bind
from runtime.law.jams import hopf_control, jam_branch, ring_mode
from runtime.law.lattice import LawRing, law_values
from runtime.traffic.travelling import TravellingWaveError
from tests.support.laws import idm

N_CARS, H = 100, 25.0


def test_jam_branch_solves_the_lattice_equation_down_to_the_sources_value():
    mod = idm()
    a_values = (1.3, 1.1, 0.9, 0.73)
    branch = jam_branch(mod, N_CARS, H, a_values)
    assert branch.stopped_by.startswith("reached") and [r.a for r in branch.records] == list(a_values)
    amplitudes = [r.amplitude for r in branch.records]
    assert all(x < y for x, y in itertools.pairwise(amplitudes))  # the jam deepens as a falls
    for r in branch.records:
        w = r.wave
        ring = LawRing(mod, N_CARS, w.p, H)
        res = ring.residual(np.asarray(w.X), w.v, w.u, law_values(mod, a=r.a), H)
        assert float(np.max(np.abs(res))) < 1e-10 and r.residual < 1e-10
        assert r.h_min < H < r.h_max and r.h_min > mod.H_MIN
        assert r.c == pytest.approx(r.u - r.v * H) and r.c < 0  # the jam moves against the traffic
        assert float(np.mean(w.f)) == pytest.approx(0, abs=1e-9)  # the mean headway stayed h


def test_jam_branch_meets_the_rings_hopf_bifurcation():
    """Near a_H, at a = a_H (1 - d): amplitude^2 / (a_H - a) = s0 + s1 d (a Hopf bifurcation: the d = 4e-3 value
    predicted from d = 1e-3, 2e-3 to 1 %, s0 > 0) and v = v0 + O(d) with v0 the linear phase speed of ring mode 1
    (v0 extrapolated from d = 1e-3, 2e-3 to 1e-5; the raw v at d = 1e-3 is 2e-4 off)."""
    mod = idm()
    a_h = hopf_control(mod, N_CARS, H, 1.0)
    assert ring_mode(mod, N_CARS, H, a_h).real == pytest.approx(0, abs=1e-12)
    d = (1e-3, 2e-3, 4e-3)
    branch = jam_branch(mod, N_CARS, H, [a_h * (1 - x) for x in d])
    s = [r.amplitude**2 / (a_h - r.a) for r in branch.records]
    assert abs(s[0] + 3 * (s[1] - s[0]) - s[2]) < 0.01 * s[2]
    assert s[0] - (s[1] - s[0]) > 0
    assert branch.records[2].amplitude > 1.9 * branch.records[0].amplitude  # ~ sqrt(4): not a linear onset
    phase_speed = abs(ring_mode(mod, N_CARS, H, a_h).imag) / (2 * math.pi / N_CARS)
    v0 = 2 * branch.records[0].v - branch.records[1].v
    assert v0 == pytest.approx(phase_speed, rel=1e-5)
    assert branch.records[0].v != pytest.approx(phase_speed, rel=1e-4)


def test_rk4_started_on_the_wave_keeps_it():
    """The stepper (its own RK4 kernel, not the lattice's equations) started on the wave's headways and speeds at the
    cars, headways perturbed by 1e-3 m, keeps the wave's extremes to 1e-2 m over 5000 s (the jam passes the ring's
    100 cars about 30 times); the same run from the wave with its speeds set to the uniform V_e(h) leaves them."""
    mod = idm()
    a = 1.1
    (rec,) = jam_branch(mod, N_CARS, H, [a]).records
    w = rec.wave
    headways, speeds = H + np.asarray(w.f)[:: w.p], w.speeds()[:: w.p]
    headways = headways + 1e-3 * np.random.default_rng(1).standard_normal(N_CARS)
    headways += H - headways.mean()
    assert 5000.0 * rec.v > 25 * N_CARS
    for wrong, state in ((False, (headways, speeds)), (True, (headways, np.full(N_CARS, rec.u)))):
        run = runtime.simulate(bind(mod, {"a": a}), N_CARS, h=H, t_max=5000.0, init="state", state=state,
                               sample_interval=500.0)
        gap = max(abs(float(run.h_max[-1]) - rec.h_max), abs(float(run.h_min[-1]) - rec.h_min))
        assert (gap > 0.1) if wrong else (gap < 1e-2), (wrong, gap)


@pytest.mark.full
def test_jam_branch_meets_a_long_rk4_run_of_the_ring():
    mod = idm()
    a = 1.30
    assert ring_mode(mod, N_CARS, H, a, 2).real < 0 < ring_mode(mod, N_CARS, H, a, 1).real  # only mode 1 grows
    (rec,) = jam_branch(mod, N_CARS, H, [a]).records
    run = runtime.simulate(bind(mod, {"a": a}), N_CARS, h=H, t_max=4.0e5, init="perturbed", seed=1,
                           sample_interval=1.0e4)
    h_max, h_min = np.asarray(run.h_max), np.asarray(run.h_min)
    assert h_max[0] - h_min[0] < 0.01 * rec.amplitude  # it started near the uniform flow
    assert abs(h_max[-1] - rec.h_max) < 0.01 and abs(h_min[-1] - rec.h_min) < 0.01  # the cars sample the profile


@pytest.mark.full  # 400 cars; the default tier starts the IDM from its KdV soliton in test_kdv_lattice.py
def test_jam_branch_reaches_the_wave_started_from_the_kdv_soliton():
    """Two starts, one wave: the branch from the ring's Hopf point at h_c (N = 400) and Newton from the KdV soliton
    (p = 1 there, 2 here) give the same speed to 1e-9 and dip to 1e-3 (grid extremes); the dip is the soliton's."""
    from tests.runtime.law.test_kdv_lattice import RING, soliton, theory

    eps = 0.1
    k = theory()
    n_cars = round(RING / eps)
    branch = jam_branch(idm(), n_cars, k["h_c"], [k["a_c"] * (1 - eps**2)])
    (rec,) = branch.records
    ref = soliton(eps)
    assert rec.residual < 1e-10 and branch.hopf < k["a_c"]
    assert rec.v == pytest.approx(ref.v, rel=1e-9)
    assert rec.h_min - rec.h_max == pytest.approx(float(ref.f.min() - ref.f.max()), rel=1e-3)
    # a dip of the soliton's sign and order (eps^2 amplitude, to O(eps^2) relative: 19 % measured at eps = 0.1)
    assert 0.5 < (rec.h_min - rec.h_max) / (eps**2 * k["amplitude"]) < 1


def test_no_jam_above_the_rings_hopf_point_is_refused():
    mod = idm()
    a_h = hopf_control(mod, N_CARS, H, 1.0)
    with pytest.raises(TravellingWaveError, match=r"idm: a = .* is not below the ring's Hopf point a_H = .*N = 100"):
        jam_branch(mod, N_CARS, H, [a_h * 1.001, 1.0])


def test_a_ring_stable_at_every_requested_value_is_refused():
    with pytest.raises(TravellingWaveError, match=r"idm: ring mode 1 of N = 100 cars at h = 60 is stable at a = 0.73"):
        jam_branch(idm(), N_CARS, 60.0, [0.73])


@pytest.mark.parametrize("kwargs, match", [({"n_cars": 4}, "n_cars an integer >= 8"), ({"h": 3.0}, "a mean headway h > H_MIN"),
                                           ({"a_values": []}, "positive finite values of a")])
def test_bad_arguments_are_refused_naming_model_and_parameter(kwargs, match):
    args = {"n_cars": N_CARS, "h": H, "a_values": [1.0], **kwargs}
    with pytest.raises(ValueError, match=f"idm: jam_branch needs {match}"):
        jam_branch(idm(), **args)


def test_a_module_of_another_family_is_refused():
    from runtime.core.loader import load_generated

    with pytest.raises(ValueError, match=r"gov_paper: jam_branch needs a law module .*got family 'traffic'"):
        jam_branch(load_generated("gov_paper"), N_CARS, H, [1.0])



def test_a_jam_the_grid_cannot_resolve_stops_the_branch_saying_why(monkeypatch):
    """At a = 0.73 the jam needs 3 points per car (docs/law/idm.md); with the grid capped at 2 the branch stops there,
    saying why, and keeps the points before."""
    import runtime.law.jams as J

    monkeypatch.setattr(J, "P_MAX", 2)
    branch = jam_branch(idm(), N_CARS, H, [1.0, 0.73])
    assert [r.a for r in branch.records] == [1.0] and branch.records[0].p == 2
    assert re.match(r"idm: the jam at a = .* is not resolved on 2 points per car .* P_MAX = 2", branch.stopped_by), \
        branch.stopped_by

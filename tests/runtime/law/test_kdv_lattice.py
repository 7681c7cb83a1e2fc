"""The KdV reduction held against the exact lattice (issue 19 item 4, the KdV part): the IDM, the paper's law off h_c.

eps, for a law whose reduction is KdV: the distance from the neutral curve in the control parameter,

    a = a_c (1 - s eps^2),   s = KDV["control_side"]   (the side on which the selected soliton exists),

at the critical point: the ring's mean headway is h_c, where the neutral curve a_n(h) has its maximum a_c. For
the IDM s = +1, the linearly unstable side. The theory (:func:`derive.law.reduction.kdv_coefficients`, eq.
r = eps^2 amplitude sech^2(eps (n + c t) / width), c = speed + eps^2 speed_shift) is computed by derive's mpmath
reduction of the sympy law (tests/support/reduction_laws.py), independently of the lattice; the lattice wave is
Newton's solution of the advance-delay equation s^2 X'' = F(...) built from the module's own kernels
(runtime.law.travelling.solve, started from the soliton), on N = L / eps cars (L = 40: the soliton's tails,
exp(-eps N / width) ~ 1e-7, do not meet round the ring).

On the ring the mean headway is fixed, so the background under the soliton sits at h_bg = h_c + delta with
delta = -2 eps amplitude width / N (the soliton's mass spread over the ring), which moves the linear speed to
V_e'(h_bg) = speed + V_e''(h_c) delta; the soliton's own shift is measured from there. The lattice values

    dip   = (min f - max f) / eps^2                 -> amplitude     (negative: a jam is a headway dip)
    shift = (v - V_e'(h_bg)) / eps^2                -> speed_shift
    width = eps (sum of f - max f) / (2 p dip eps^2) -> width        (the area of a sech^2 over its depth)

differ from their limits by O(eps^2) (the O(eps) correction of the profile is odd, the selection's correction
even), so the limits are fitted as c0 + c2 eps^2 + c4 eps^4 (runtime.traffic.travelling.extrapolate).

The same holds off a critical point, for a law with h_back and a soliton on the linearly stable side: the paper's
model written as a law (tests/data/law_gov_fixture.py) at h0 = 5/2 (V_e'' != 0 there, so KdV), a = a_n(h0) (1 + eps^2)
(control_side = -1). Off the neutral curve's extremum the background must sit at h0 itself (a_n moves at first
order in h), so there the ring's mean headway is h0 - delta and the speed shift is measured from V_e'(h0).
"""

from __future__ import annotations

from functools import cache
from types import ModuleType

import mpmath
import numpy as np
import pytest

from derive.law import kdv
from derive.law.reduction import kdv_coefficients, reduce_law
from runtime.law.lattice import headway_to_positions
from runtime.law.travelling import solve, travelling_wave
from runtime.traffic.travelling import TravellingWaveError, extrapolate
from tests.support.laws import WILSON_WARD, gov_law, idm
from tests.support.reduction_laws import IDM, a, idm_critical, uv_law

#: eps N: the ring in units of 1/eps cars
RING = 40
#: default tier (a few seconds) and second tier (--full / --runslow)
EPS_SHORT = (0.1, 0.07, 0.05)
EPS_FULL = (0.05, 0.035, 0.025)
#: the paper's law: its soliton is narrower (width/eps ~ 10 cars), 2 points per car, a shorter ring
PAPER_H0, PAPER_RING, PAPER_P = "2.5", 20, 2
PAPER_EPS_SHORT = (0.2, 0.14, 0.1)
PAPER_EPS_FULL = (0.1, 0.07, 0.05)


@cache
def theory() -> dict:
    """h_c, a_c and the IDM's KdV constants at its critical point, floats (derive's reduction, not the lattice)."""
    h_c, a_c, v_c, at = idm_critical()
    red = reduce_law(IDM, at, h_c, v_c, control=a)
    assert red.kind == "KdV", red.reason
    return {"h_c": float(h_c), "a_c": float(a_c), **{k: float(x) for k, x in red.kdv.items()}}


def law_module():
    mod = idm()
    assert {k: float(x) for k, x in mod.PARAMETERS.items()} == WILSON_WARD, "the IDM module's parameters moved"
    return mod


def soliton(eps: float, side: float | None = None, p: int = 1):
    """The lattice wave at a = a_c (1 - side eps^2), h = h_c, N = RING / eps, from the KdV soliton as the guess."""
    k, mod = theory(), law_module()
    side = k["control_side"] if side is None else side
    n_cars = round(RING / eps)
    values = dict(mod.PARAMETERS, a=k["a_c"] * (1 - side * eps**2))
    values = tuple(float(values[n]) for n in mod.PARAMETERS)
    x = np.arange(n_cars * p) / p
    f = eps**2 * k["amplitude"] / np.cosh(eps * (x - n_cars / 2) / k["width"]) ** 2
    X0 = headway_to_positions(f - f.mean(), p)
    c = k["speed"] + eps**2 * k["speed_shift"]
    return solve(mod, n_cars, p, k["h_c"], values, X0, c, float(mod.equilibrium_speed(k["h_c"], *values)))


def measured(eps: float) -> dict:
    """The lattice's dip, shift and width at eps (module docstring)."""
    k, w = theory(), soliton(eps)
    assert w.residual < 1e-10
    f = np.asarray(w.f)
    depth = float(f.min() - f.max())
    delta = -2 * eps * k["amplitude"] * k["width"] / w.n_cars
    c_bg = k["speed"] + 2 * k["quadratic"] * delta
    return {"amplitude": depth / eps**2, "speed_shift": (w.v - c_bg) / eps**2,
            "width": eps * float(np.sum(f - f.max())) / w.p / (2 * depth)}


def test_idm_reduction_is_kdv_with_a_soliton_on_the_unstable_side():
    """The premise of the tests below: the IDM's critical point is KdV, its selected soliton a headway dip at a < a_c."""
    k = theory()
    assert k["control_side"] == 1
    assert k["amplitude"] < 0 < k["width"]
    assert k["h_c"] - 5 - 2 > 0.05**2 * abs(k["amplitude"])  # the dip at eps = 0.05 keeps the gap above s0


def _assert_tends_to_the_soliton(eps: np.ndarray, rows: list[dict], k: dict, tol: float) -> None:
    """The lattice's amplitude, speed_shift and width extrapolated to eps = 0 (c0 + c2 eps^2 + c4 eps^4) equal the
    reduction's to tol, and the approach is O(eps^2): the error at the smallest eps is about (eps_min/eps_max)^2 of
    the largest's, so below half of it."""
    for key in ("amplitude", "speed_shift", "width"):
        limit, _ = extrapolate(eps, np.array([r[key] for r in rows]))
        assert abs(limit / k[key] - 1) < tol, (key, limit, k[key])
        errors = [abs(r[key] / k[key] - 1) for r in rows]
        assert errors[-1] < 0.5 * errors[0], (key, errors)


@pytest.mark.slow
def test_lattice_soliton_meets_the_kdv_amplitude_speed_and_width(runslow):
    """As eps -> 0 the lattice's dip / eps^2, speed shift / eps^2 and width * eps tend to the reduction's amplitude,
    speed_shift and width (fit c0 + c2 eps^2 + c4 eps^4): to 1e-2 from eps = 0.1, 0.07, 0.05, to 1e-4 from
    eps = 0.05, 0.035, 0.025 (second tier). The raw eps = 0.1 values are off by far more (not trivially)."""
    eps = np.array(EPS_FULL if runslow else EPS_SHORT)
    rows = [measured(float(e)) for e in eps]
    k = theory()
    _assert_tends_to_the_soliton(eps, rows, k, 1e-4 if runslow else 1e-2)
    if not runslow:
        assert abs(rows[0]["amplitude"] / k["amplitude"] - 1) > 0.1


def test_no_soliton_on_the_other_side_of_the_neutral_curve():
    """At a = a_c (1 + eps^2) (linearly stable at every headway) the same guess relaxes onto the uniform flow:
    the selection's side is the lattice's."""
    with pytest.raises(TravellingWaveError, match=r"fell onto the uniform flow|did not converge"):
        soliton(0.1, side=-theory()["control_side"])


def kdv_module(**kdv_changes) -> ModuleType:
    """The IDM module as a KdV law module: REDUCTION, KDV (derive's reduction), CONTROL_C and H_C added."""
    k, mod = theory(), law_module()
    out = ModuleType(mod.__name__)
    out.__dict__.update({n: x for n, x in vars(mod).items() if n != "__name__"})
    kdv = {n: x for n, x in k.items() if n not in ("h_c", "a_c")}
    out.__dict__.update(REDUCTION="KdV", KDV={**kdv, **kdv_changes}, CONTROL_C=k["a_c"], H_C=k["h_c"])
    for n in [n for n, x in kdv_changes.items() if x is None]:
        del out.KDV[n]
    return out


def test_travelling_wave_starts_a_kdv_law_from_its_soliton():
    """runtime.law.travelling_wave(mod, eps, N) of a KdV law (the guess: runtime.law.kdv.soliton_guess) lands on the
    wave solved here from this file's own soliton, at p = 2 points per car against p = 1 (same speed to 1e-9)."""
    eps = 0.1
    wave = travelling_wave(kdv_module(), eps, round(RING / eps))
    assert wave.residual < 1e-10 and wave.p == 2
    assert wave.control == pytest.approx(theory()["a_c"] * (1 - eps**2), rel=1e-15)
    ref = soliton(eps)
    assert wave.v == pytest.approx(ref.v, rel=1e-9)
    assert wave.f.min() - wave.f.max() == pytest.approx(ref.f.min() - ref.f.max(), rel=1e-3)  # grid extremes


def test_kdv_law_without_a_soliton_is_refused():
    with pytest.raises(TravellingWaveError, match=r"KDV has no soliton to start a travelling wave from.*missing amplitude"):
        travelling_wave(kdv_module(amplitude=None), 0.1, 400)


def test_kdv_soliton_on_the_stable_side_is_refused():
    with pytest.raises(TravellingWaveError, match=r"exists at a = CONTROL_C \(1 \+ eps\^2\) \(control_side = -1"):
        travelling_wave(kdv_module(control_side=-1.0), 0.1, 400)


@cache
def paper_theory() -> dict:
    """a_n(h0) and the KdV constants of the paper's law F = a (U(h) V(h_back) - v) at h0 = 5/2 (derive's reduction)."""
    F, params, _ = uv_law("gov_paper")
    h0 = mpmath.mpf(PAPER_H0)
    a_n, v_n, at = kdv.neutral_point(F, {a: 1, **params}, h0, control=a)
    k = kdv_coefficients(F, at, h0, v_n, control=a)
    return {"h0": float(h0), "a_n": float(a_n), "v": float(v_n), **{n: float(x) for n, x in k.items()}}


def paper_measured(eps: float) -> dict:
    """The paper's law's lattice soliton at a = a_n (1 - side eps^2), background h0 (module docstring)."""
    k, mod = paper_theory(), gov_law()
    n_cars, p = round(PAPER_RING / eps), PAPER_P
    mean = k["h0"] + 2 * eps * k["amplitude"] * k["width"] / n_cars
    x = np.arange(n_cars * p) / p
    f = eps**2 * k["amplitude"] / np.cosh(eps * (x - n_cars / 2) / k["width"]) ** 2
    values = (k["a_n"] * (1 - k["control_side"] * eps**2),)
    w = solve(mod, n_cars, p, mean, values, headway_to_positions(f - f.mean(), p), k["speed"] + eps**2 * k["speed_shift"],
              k["v"])
    assert w.residual < 1e-10
    f = np.asarray(w.f)
    depth = float(f.min() - f.max())
    return {"amplitude": depth / eps**2, "speed_shift": (w.v - k["speed"]) / eps**2,
            "width": eps * float(np.sum(f - f.max())) / p / (2 * depth)}


@pytest.mark.slow
def test_paper_law_off_its_inflection_meets_the_kdv_soliton(runslow):
    """The paper's law at h0 = 5/2: KdV with its soliton on the stable side; the lattice's dip / eps^2, speed shift /
    eps^2 and width * eps tend to amplitude, speed_shift, width: to 1e-3 from eps = 0.2, 0.14, 0.1, to 1e-5 from
    eps = 0.1, 0.07, 0.05 (second tier)."""
    k = paper_theory()
    assert k["control_side"] == -1 and k["amplitude"] < 0
    eps = np.array(PAPER_EPS_FULL if runslow else PAPER_EPS_SHORT)
    rows = [paper_measured(float(e)) for e in eps]
    _assert_tends_to_the_soliton(eps, rows, k, 1e-5 if runslow else 1e-3)

"""The exact lattice of any law (issue 19 item 4): travelling waves and lattice eigenvalues.

The paper's model written as a law must give the traffic path's wave and slow eigenvalue; the lattice
must meet the mKdV theory (A, gamma*) as eps -> 0; the wave must be a state the lattice ODE carries
unchanged (solve_ivp, independent of the spectral grid); every refusal has its test."""

from __future__ import annotations

import math
from types import ModuleType

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from runtime.core.loader import load_generated
from runtime.law.eigen import dense_spectrum, linearise, slow_mode
from runtime.law.lattice import LawRing, WaveEquations, headway_to_positions
from runtime.law.travelling import travelling_wave
from runtime.traffic.stability import slow_mode as traffic_slow_mode
from runtime.traffic.travelling import TravellingWaveError, extrapolate
from runtime.traffic.travelling import travelling_wave as traffic_wave
from tests.tiers import first_in_default

EPS = np.array([1 / 4, 1 / 8, 1 / 16])


@pytest.mark.parametrize(("eps", "n_cars"), [(0.25, 64), (0.125, 128)])
def test_paper_law_gives_the_traffic_wave(paper_law, eps, n_cars):
    """Same speed to 1e-10 and the same profile up to its phase (|Fourier coefficients| to 1e-10)."""
    law = travelling_wave(paper_law, eps, n_cars)
    uv = traffic_wave(load_generated("generated/gov_paper.py"), eps, n_cars, p=law.p)
    assert law.residual < 1e-10
    assert law.v == pytest.approx(uv.v, rel=1e-10)
    assert np.max(np.abs(np.abs(np.fft.rfft(law.f)) - np.abs(np.fft.rfft(uv.f)))) / len(law.f) < 1e-10
    assert law.amplitude == pytest.approx(uv.amplitude, rel=1e-5)  # grid extremes of two phases of one wave


def test_public_travelling_wave_dispatches_on_the_family(paper_law):
    """runtime.travelling_wave takes a law module (runtime.families) as it takes a traffic one."""
    import runtime

    law = runtime.travelling_wave(paper_law, 0.25, 32)
    assert isinstance(law, type(travelling_wave(paper_law, 0.25, 32))) and law.residual < 1e-10
    uv = runtime.travelling_wave(load_generated("generated/gov_paper.py"), 0.25, 32, p=law.p)
    assert law.v == pytest.approx(uv.v, rel=1e-10)


def _lattice_limits(mod, residual: float):
    """The waves at eps = 1/4, 1/8, 1/16 (eps N = 32), each solved below ``residual``, and A and gamma* extrapolated
    from them (fit c0 + c2 eps^2 + c4 eps^4, as the validator does)."""
    waves = [travelling_wave(mod, float(e), int(32 / e)) for e in EPS]
    assert all(w.residual < residual for w in waves)
    amp, _ = extrapolate(EPS, np.array([w.amplitude for w in waves]))
    gam, _ = extrapolate(EPS, np.array([w.gamma(mod.C0) for w in waves]))
    return waves, amp, gam


def test_lattice_meets_the_mkdv_amplitude_and_gamma_star(paper_law):
    waves, amp, gam = _lattice_limits(paper_law, 1e-10)
    assert abs(amp / paper_law.AMPLITUDE - 1) < 1e-4
    assert abs(gam / paper_law.GAMMA_STAR - 1) < 1e-5
    # and not trivially: the raw eps = 1/4 values are off by far more
    assert abs(waves[0].amplitude / paper_law.AMPLITUDE - 1) > 1e-3


@pytest.mark.parametrize("name", first_in_default(["fvdm", "ovrv"]))
def test_laws_with_a_relative_speed_meet_their_mkdv_amplitude_and_gamma_star(name):
    """The same for the shipped laws whose F has dv (FVDM, OVRV): their kink chain has the terms the U, V form lacks
    (X_DR, the dv term of M), held here against the lattice. Measured: A to 2e-5 (FVDM), 1e-6 (OVRV), gamma* to 1e-7."""
    mod = load_generated(f"generated/{name}.py")
    assert mod.X_DR != 0  # the relative-speed term of eq. M is present
    waves, amp, gam = _lattice_limits(mod, 1e-9)
    assert abs(amp / mod.AMPLITUDE - 1) < 1e-4 and abs(gam / mod.GAMMA_STAR - 1) < 1e-6
    assert abs(waves[0].amplitude / mod.AMPLITUDE - 1) > 1e-3


def test_wave_is_carried_by_the_lattice_ode(paper_law):
    """The lattice x_n'' = F integrated by DOP853 (its own right-hand side, no spectral grid) from the wave's
    state for one car period 1/v: the headways are the wave's, shifted by one car (to 1e-8)."""
    wave = travelling_wave(paper_law, 0.25, 32)
    n, p, h = wave.n_cars, wave.p, wave.h
    values = wave.values
    x0 = np.arange(n) * h + np.asarray(wave.X)[::p]
    v0 = wave.speeds()[::p]
    acc = np.vectorize(paper_law.acceleration)

    def rhs(_, y):
        x, v = y[:n], y[n:]
        gaps = np.roll(x, -1) - x
        gaps[-1] += n * h
        return np.concatenate([v, acc(gaps, np.roll(v, -1) - v, v, np.roll(gaps, 1), *values)])

    sol = solve_ivp(rhs, (0, 1 / wave.v), np.concatenate([x0, v0]), method="DOP853", rtol=1e-12, atol=1e-12)
    x = sol.y[:n, -1]
    gaps = np.roll(x, -1) - x
    gaps[-1] += n * h
    # after 1/v the pattern has moved one car upstream: car n now has the headway car n+1 had
    assert np.max(np.abs(gaps - (h + np.roll(np.asarray(wave.f)[::p], -1)))) < 1e-8
    assert np.mean(sol.y[n:, -1]) == pytest.approx(wave.u, rel=1e-8)


def test_jacobian_is_exact(idm):
    """The Jacobian of the law's ring equations against central differences (the IDM: dv and v both enter)."""
    ring = LawRing(idm, 12, 2, 30.0)
    rng = np.random.default_rng(3)
    X = 0.5 * rng.standard_normal(ring.m)
    eq = WaveEquations(ring, X)
    values = tuple(idm.PARAMETERS.values())
    y = np.concatenate([X - X.mean(), [0.4, 13.0]])
    jac = eq.jacobian(y, values)
    step = 1e-6
    numeric = np.array([(eq.value(y + step * e, values) - eq.value(y - step * e, values)) / (2 * step)
                        for e in np.eye(len(y))]).T
    assert np.max(np.abs(jac - numeric)) < 1e-6 * np.max(np.abs(jac))


def test_headway_to_positions_inverts_the_difference():
    p, n = 3, 10
    x = np.arange(n * p) / p
    f = 0.3 * np.sin(2 * np.pi * x / n) + 0.1 * np.cos(6 * np.pi * x / n)
    X = headway_to_positions(f, p)
    assert np.max(np.abs(np.roll(X, -p) - X - f)) < 1e-13
    assert abs(X.mean()) < 1e-14


def test_slow_eigenvalue_equals_the_traffic_path(paper_law):
    law = slow_mode(paper_law, 0.25, 32)
    uv = traffic_slow_mode("generated/gov_paper.py", 0.25, 32, p=law.p)
    assert law.rate == pytest.approx(uv.rate, rel=1e-8)
    assert abs(law.imag) < 1e-10 and law.residual < 1e-10
    assert len(law.neutral) == 2  # the translation and the common shift of every car


def test_dense_spectrum_has_two_neutral_modes_and_decays(paper_law):
    wave = travelling_wave(paper_law, 0.25, 16, p=2)
    lam = dense_spectrum(linearise(wave))
    near_zero = np.sort(np.abs(lam))[:3]
    assert near_zero[1] < 1e-9 < 1e-4 < near_zero[2]
    assert np.max(np.sort(lam.real)[:-2]) < 0  # every other mode decays: the jam is stable


# --- refusals ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(("eps", "n_cars"), [(0.0, 64), (1.0, 64), (0.25, 7), (0.25, 64.0)])
def test_bad_eps_or_ring_is_refused(paper_law, eps, n_cars):
    with pytest.raises(TravellingWaveError, match="need 0 < eps < 1 and an integer N >= 8"):
        travelling_wave(paper_law, eps, n_cars)


def _copy(mod, **changes) -> ModuleType:
    out = ModuleType(mod.__name__)
    out.__dict__.update({k: v for k, v in vars(mod).items() if k != "__name__"})
    out.__dict__.update(changes)
    return out


def test_law_without_critical_point_is_refused(paper_law):
    mod = _copy(paper_law, CONTROL_C=math.nan, CRITICAL_REASON="stable at every headway")
    with pytest.raises(TravellingWaveError, match=r"needs the law's critical point.*stable at every headway"):
        travelling_wave(mod, 0.25, 64)


def test_law_without_reduction_is_refused(idm):
    mod = _copy(idm, REDUCTION="none", REDUCTION_REASON="no reduction derived")
    with pytest.raises(TravellingWaveError, match="no weakly nonlinear theory to start a travelling wave from"):
        travelling_wave(mod, 0.25, 64)


def test_newton_landing_on_the_uniform_flow_is_refused(paper_law):
    """Far above the critical point there is no jam: from the theory's profile Newton finds the uniform flow."""
    mod = _copy(paper_law, CONTROL_C=paper_law.CONTROL_C * 1.6)
    with pytest.raises(TravellingWaveError, match=r"fell onto the uniform flow|did not converge"):
        travelling_wave(mod, 0.25, 64)


def test_a_law_bound_at_another_control_value_keeps_its_theory_and_its_wave():
    """eps sets the control (CONTROL_C (1 - eps^2)), so a law bound at another value of its control has the same
    critical point, kink constants and exact jam as the plain module (the FVDM: mKdV at its inflection)."""
    from runtime import bind

    plain = load_generated("generated/fvdm.py")
    bound = bind(plain, {plain.CONTROL: 0.5})
    for name in ("H_C", "CONTROL_C", "GAMMA_STAR", "AMPLITUDE", "THETA_PLUS", "THETA_MINUS"):
        assert getattr(bound, name) == getattr(plain, name), name
    assert bound.coexistence_curve(0.7) == plain.coexistence_curve(0.7)
    ours, theirs = travelling_wave(bound, 0.25, 64), travelling_wave(plain, 0.25, 64)
    assert ours.v == theirs.v and np.array_equal(ours.f, theirs.f)


def test_a_law_bound_at_other_values_of_its_other_parameters_is_refused():
    """Derive computed the kink constants at the defaults only: travelling_wave names the values and the command that
    derives the law there, instead of starting Newton from constants that are nan (or belong to other values)."""
    from runtime import bind

    plain = load_generated("generated/fvdm.py")
    assert math.isnan(plain.constants(**{"lambda": 0.6})["GAMMA_STAR"])
    # C1 = 0.05: V' <= V2 C1 = 0.40 < lambda, kappa_n = 2 (V' - lambda) < 0 everywhere: no critical point, every
    # critical constant nan together (V_e'' still vanishes at h = 5 + 1.57 / C1: H_C was given without CONTROL_C)
    lost = plain.constants(C1=0.05)
    assert all(math.isnan(lost[k]) for k in ("H_C", "CONTROL_C", "V_C")) and lost["H_LINEAR"] == plain.H_LINEAR
    with pytest.raises(TravellingWaveError, match=r"fvdm: the mKdV constants .* derived at the model's defaults "
                                                  r"\(lambda = 0.5\), not at lambda = 0.6: .*--set lambda=0.6"):
        travelling_wave(bind(plain, {"lambda": 0.6}), 0.25, 64)
    idm = load_generated("generated/idm.py")
    with pytest.raises(TravellingWaveError, match=r"idm: the KdV constants .* not at b = 2"):
        travelling_wave(bind(idm, {"b": 2.0}), 0.25, 64)

"""The granular theory side against first principles: the scales of eq. (4) and the theory curve.

What is held here, and against what (none of it uses the symbolic derivation):

* ``scaled_variables(mu)``'s eps, z_scale and tau_scale: from the exact Bloch growth rate of the
  linearised lattice (eq. 1d_powder), sigma^2 + zeta sigma = g(theta), written in this file with
  U~'(h_c), phi''(h_c) from mpmath.diff of the model's own functions and T_c found as the
  temperature where the theta^2 coefficient of Re sigma_+ vanishes. The scales are the ones that
  turn its Taylor coefficients into eq. (4), lambda_k = -i k^3 - eps k^2 (1 + k^2).
* ``xi_factor``: the response of one lattice mode, R'' + zeta R' - g R = F(t), to a periodic force at
  its resonance, against eq. (4)'s response xi_factor F / (i Omega - lambda_k).
* ``D_xi``: the stationary variance of that lattice mode under white noise, from the Lyapunov
  equation of the second-order system (exact), against eq. (4)'s D_xi l / (2 |Re lambda_k|).
* ``runtime.granular.validate.theory_curve``: its P at the simulation's f (cycles per record of
  t_max) against the cosine transform of S_k(tau_scale t) done here in lab time t, so the frequency
  mapping f -> f_tau is not restated but follows from tau = tau_scale t.
"""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
import sympy as sp

from derive.model import H, load_model
from tests.conftest import GRANULAR_MODELS, ROOT, load_generated
from tests.tiers import first_in_default

NUS = (mpmath.mpf("1e-4"), mpmath.mpf("1e-6"))  # T = T_c (1 + nu): eq. (4) is the nu -> 0 limit
KS = (0.5, 1.0, 2.0)  # scaled wave numbers k = theta / z_scale


class Lattice:
    """The linearised ring of eq. (1d_powder) about h_c, one Bloch mode r_n ~ exp(i theta n)."""

    def __init__(self, name: str) -> None:
        self.mod = load_generated(name)
        model = load_model(ROOT / "models" / f"{name}.py")
        u = sp.lambdify(H, model.functions["U"], "mpmath")
        phi = sp.lambdify(H, model.functions["phi"], "mpmath")
        self.zeta = mpmath.mpf(sp.N(model.constants["zeta"], 50))
        h_c = mpmath.mpf(self.mod.CONSTANTS_30["H_C"])
        self.c0, self.phi2 = mpmath.diff(u, h_c), mpmath.diff(phi, h_c, 2)
        # the critical temperature: where long waves are marginal (theta^2 coefficient of Re sigma_+ = 0)
        self.t_c = mpmath.findroot(lambda t: mpmath.taylor(lambda th: self.sigma(th, t), 0, 2)[2].real,
                                   mpmath.mpf(self.mod.T_C) * mpmath.mpf("1.01"))

    def g(self, theta, temperature):
        """zeta [U~'(h_c) (r_{n+1} - r_{n-1})/2] + T phi'' (r_{n+1} + r_{n-1} - 2 r_n) on exp(i theta n)."""
        return 1j * self.zeta * self.c0 * mpmath.sin(theta) - 2 * temperature * self.phi2 * (1 - mpmath.cos(theta))

    def sigma(self, theta, temperature):
        """The root of sigma^2 + zeta sigma = g that vanishes at theta = 0 (the slow branch)."""
        return -self.zeta / 2 + mpmath.sqrt(self.zeta**2 / 4 + self.g(theta, temperature))

    def variance(self, theta, temperature, intensity):
        """<|R|^2> of R'' + zeta R' - g R = F, <F(t) F*(t')> = intensity delta(t - t'): the Lyapunov equation
        A P + P A^H + diag(0, intensity) = 0 of Y = (R, R'), solved as a 4 x 4 linear system in mpmath."""
        a = mpmath.matrix([[0, 1], [self.g(theta, temperature), -self.zeta]])
        system = mpmath.zeros(4, 4)
        for i in range(2):
            for j in range(2):
                for k in range(2):
                    system[i + 2 * j, k + 2 * j] += a[i, k]
                    system[i + 2 * j, i + 2 * k] += mpmath.conj(a[j, k])
        return mpmath.lu_solve(system, mpmath.matrix([0, 0, 0, -intensity]))[0].real

    def response(self, theta, temperature, omega):
        """R / F for a force F exp(i omega t) on the mode."""
        return 1 / (-(omega**2) + 1j * self.zeta * omega - self.g(theta, temperature))


@pytest.fixture(scope="module", params=first_in_default(GRANULAR_MODELS))
def lattice(request) -> Lattice:
    with mpmath.workdps(40):
        return Lattice(request.param)


def _relative(a, b) -> float:
    return float(abs(a / b - 1))


def test_critical_temperature_of_the_lattice(lattice):
    assert _relative(lattice.t_c, lattice.mod.T_C) < 1e-15


def test_scales_of_eq4_from_the_exact_dispersion(lattice):
    """sigma_+ - i c0 theta = k2 theta^2 + i k3 theta^3 + k4 theta^4 + ...; with theta = b k, tau = s t eq. (4)
    needs k3 b^3 / s = -1 and k2 b^2 / s = k4 b^4 / s = -eps, i.e. b^2 = k2 / k4, s = -k3 b^3, eps = -k2 b^2 / s.
    At T = T_c (1 + nu) these hold to O(nu) (k3, k4 move with nu): the generated scales are their limit. Measured
    relative differences: 2e-6 ... 2e-5 at nu = 1e-6, 100 times more at 1e-4."""
    errors, growth = [], []
    with mpmath.workdps(40):
        for nu in NUS:
            c = mpmath.taylor(lambda th, t=lattice.t_c * (1 + nu): lattice.sigma(th, t), 0, 4)
            assert abs(c[0]) < 1e-35 and abs(c[1] - 1j * lattice.c0) < 1e-30
            k2, k3, k4 = c[2].real, c[3].imag, c[4].real
            b = mpmath.sqrt(k2 / k4)
            s = -k3 * b**3
            eps = -k2 * b**2 / s
            sv = lattice.mod.scaled_variables(-float(nu))
            errors.append([_relative(b, sv["z_scale"]), _relative(s, sv["tau_scale"]), _relative(eps, sv["eps"])])
            # and the scaled growth rate itself at finite k (measured: relative errors 1.1 nu ... 116 nu)
            row = []
            for k in KS:
                theta = mpmath.mpf(sv["z_scale"]) * k
                lam = (lattice.sigma(theta, lattice.t_c * (1 + nu)) - 1j * lattice.c0 * theta) / sv["tau_scale"]
                row += [float(abs(lam.imag + k**3) / k**3), float(abs(lam.real / (sv["eps"] * k**2 * (1 + k**2)) + 1))]
            growth.append(row)
    for coarse, fine in (np.array(errors), np.array(growth)):
        assert np.all(fine < 300 * float(NUS[1]))
        assert np.all(fine < coarse / 50)  # O(nu): a wrong coefficient would leave a constant error


def test_noise_factor_is_the_lattice_response_at_resonance(lattice):
    """xi = xi_factor f: a force F exp(i omega t) on mode theta = b k drives eq. (4) with xi_factor F, whose response
    in the co-moving frame (omega = c0 theta + s Omega) is xi_factor F / (i Omega - lambda_k); at the resonance
    Omega = Im lambda_k = -k^3 that is xi_factor F / (eps k^2 (1 + k^2)). The exact second-order response agrees to
    O(sqrt(nu)) (the fast branch's share, sigma_+ / zeta): measured 1.3e-5 ... 2.1e-4 at nu = 1e-6."""
    errors = []
    with mpmath.workdps(40):
        for nu in NUS:
            sv = lattice.mod.scaled_variables(-float(nu))
            worst = 0.0
            for k in KS:
                theta = mpmath.mpf(sv["z_scale"]) * k
                omega = lattice.c0 * theta - sv["tau_scale"] * k**3
                exact = lattice.response(theta, lattice.t_c * (1 + nu), omega)
                worst = max(worst, _relative(exact, sv["xi_factor"] / (sv["eps"] * k**2 * (1 + k**2))))
            errors.append(worst)
    assert errors[1] < 1e-3
    assert errors[1] < errors[0] / 5  # O(sqrt(nu)): 10 times smaller for 100 times smaller nu


def test_noise_intensity_is_the_lattice_mode_variance(lattice):
    """<f_n f_m> = Gamma delta_nm delta(t - t') gives R_theta = sum_n r_n exp(-i theta n) a white force of intensity
    N Gamma. In eq. (4), r^(k) = int_0^l r(z) exp(-i k z) dz = b R_theta with l = N b, and <xi^ xi^*> = D_xi l, so the
    stationary <|R_theta|^2> = D_xi N / (2 b eps k^2 (1 + k^2)). The exact lattice variance agrees to O(nu):
    measured 1e-7 ... 2.4e-6 at nu = 1e-6 (a factor zeta or z_scale off in D_xi would be 50 % or 1000x)."""
    gamma, n = mpmath.mpf("1e-3"), 256
    errors = []
    with mpmath.workdps(40):
        for nu in NUS:
            sv = lattice.mod.scaled_variables(-float(nu), float(gamma))
            worst = 0.0
            for k in KS:
                theta = mpmath.mpf(sv["z_scale"]) * k
                exact = lattice.variance(theta, lattice.t_c * (1 + nu), n * gamma)
                predicted = sv["D_xi"] * n / (2 * sv["z_scale"] * sv["eps"] * k**2 * (1 + k**2))
                worst = max(worst, _relative(exact, predicted))
            errors.append(worst)
    assert errors[1] < 1e-5
    assert errors[1] < errors[0] / 50


def test_theory_curve_is_the_transform_in_lab_time():
    """theory_curve(mod, setup, m, f) is P_k(f_tau) of (form) at the simulation's f (cycles per record of t_max).
    Here: 2 s int_0^inf cos(2 pi f t / t_max) S_k(s t) dt in lab time t (tau = s t, s = tau_scale, so P_tau = s P_lab),
    by Gauss-Legendre panels (10 points per period, geometric near the cusp of S at t = 0) on S_k of
    runtime.granular.theory.structure_factor, with k = 2 pi m / l, l = N z_scale. The setup (kappa ~ 10) makes S decay by tau = 500
    and puts f_tau over the knee of P, where the transform is not flat.
    The quadrature agrees with a finer one to 2e-10 and the curve to 3.5e-7 (measured); bound: the 2e-5 accuracy of
    theory.spectrum. f s / t_max or f / t_max in place of f / (t_max s) misses by 1 % to 500 %."""
    from runtime.granular import theory as rt
    from runtime.granular.run import NoisySetup
    from runtime.granular.validate import theory_curve

    mod = load_generated("granular_paper")
    setup = NoisySetup(N=64, mu=-1 / 16, X=7.0, t_max=2.0**14)  # z_scale = 1/2, tau_scale = 1/48: neither is 1
    m, f = 4, np.array([1.0, 3.0, 10.0, 30.0, 100.0])
    curve = theory_curve(mod, setup, m, f)
    sv = mod.scaled_variables(setup.mu, setup.X**2 / 3 * setup.dt)  # Var(f) dt of the uniform noise in [-X, X]
    b, s = sv["z_scale"], sv["tau_scale"]
    length = setup.N * b
    k = 2 * np.pi * m / length
    assert curve.length == pytest.approx(length, rel=1e-15)
    assert curve.kappa == pytest.approx(sv["D_xi"] * k**2 / sv["eps"], rel=1e-15)
    assert 3 < curve.kappa < 30

    period = setup.t_max / f.max()
    t_end = 500 / s  # S_k(500) < 1e-10 S_k(0) at this kappa
    knee = 10 / s  # S_k varies on tau ~ 1 near tau = 0 (the cusp, then tau^(1/3)): geometric panels up to tau = 10
    edges = np.concatenate([[0.0], np.geomspace(1e-9 / s, knee, 40)[:-1], np.arange(knee, t_end + period, period)])
    x, w = np.polynomial.legendre.leggauss(10)
    lo, hi = edges[:-1, None], edges[1:, None]
    t, wt = ((lo + hi) / 2 + (hi - lo) / 2 * x).ravel(), ((hi - lo) / 2 * w).ravel()
    S = rt.structure_factor(s * t, k, sv["D_xi"], sv["eps"], length)
    assert S[-1] < 1e-10 * S[0]
    lab = 2 * (np.cos(2 * np.pi * np.outer(f, t) / setup.t_max) @ (wt * S))
    np.testing.assert_allclose(curve.power, s * lab, rtol=2e-5)
    assert curve.power[-1] < 0.5 * curve.power[0]  # the knee is inside the range compared
    # nu = |mu|: the study's mu = +1/64 uses the scales of -1/64
    flipped = theory_curve(mod, NoisySetup(N=64, mu=1 / 16, X=7.0, t_max=2.0**14), m, f[-3:])
    np.testing.assert_array_equal(flipped.power, curve.power[-3:])

"""The uniform flow of a law, linearised: the exact ring dispersion relation and how its instability spreads.

About the uniform flow of headway h (speed V_e(h)), a perturbation x_n ~ exp(i theta n + lambda t) of the
lattice x_n'' = F(h_n, dv_n, v_n, h_(n-1)) obeys, with z = exp(i theta) and the slopes (F_h, F_dv, F_v,
F_hb) of the generated ``acceleration_slopes`` at (h, 0, V_e, h),

    lambda^2 = b(z) lambda + c(z),   b = F_v + F_dv (z - 1),   c = F_h (z - 1) + F_hb (1 - 1/z),

for every wavenumber (real theta: the ring's modes; complex theta: the spatial growth of a wavepacket).
Its long-wave expansion lambda = lambda_1 (i theta) + lambda_2 (i theta)^2 + ... gives
lambda_1 = -(F_h + F_hb)/F_v and lambda_2 = (lambda_1^2 - (F_h - F_hb)/2 - F_dv lambda_1)/F_v, so that
Re lambda = -lambda_2 theta^2 + O(theta^4): the flow is string unstable iff -lambda_2 > 0, which for a law
without h_back is Wilson & Ward's (2011) F_h > F_v^2/2 - F_dv F_v (F_v < 0, F_h > 0).

Convective or absolute (Ward & Wilson 2011): a localised disturbance grows along the ray n = c t (c in
cars per unit time) at the rate sigma(c) = Re(lambda(theta*) + i c theta*) at the saddle point
lambda'(theta*) = -i c (the pinch point; van Saarloos 2003, eq. (2.x) "linear spreading"), which is
also min over kappa of max over real theta of Re lambda(theta + i kappa) - kappa c (an exponential
weight exp(-kappa n): this characterisation finds the saddle without choosing among spurious ones). A
fixed point of the road is the ray c_road = -V_e(h)/h (the car passing it has index (x - V_e t)/h): the
instability is absolute where sigma(c_road) > 0, else convective, upstream when the most unstable mode's
group velocity c_g = -d Im lambda/d theta lies below c_road (the disturbance drifts against the traffic
relative to the road), downstream otherwise.
"""

from __future__ import annotations

import cmath
import math

import numpy as np

#: The exponential weights (per car) and real wavenumbers of the min-max estimate of the saddle.
_KAPPAS = np.sinh(np.linspace(-2.5, 2.5, 61)) / 2
_THETAS = np.linspace(-np.pi, np.pi, 129)[:-1]


def roots(slopes, theta) -> tuple[np.ndarray, np.ndarray]:
    """The two roots lambda of the dispersion relation at (possibly complex) wavenumbers theta."""
    f_h, f_dv, f_v, f_hb = slopes
    z = np.exp(1j * np.asarray(theta, dtype=complex))
    b = f_v + f_dv * (z - 1)
    c = f_h * (z - 1) + f_hb * (1 - 1 / z)
    root = np.sqrt(b * b + 4 * c)
    return 0.5 * (b + root), 0.5 * (b - root)


def max_growth(slopes, theta) -> np.ndarray:
    """max Re lambda over both roots at real wavenumbers theta (compare the generated growth_rate)."""
    lam_a, lam_b = roots(slopes, theta)
    return np.maximum(lam_a.real, lam_b.real)


def long_wave_rate(slopes) -> float:
    """-lambda_2 (module docstring): Re lambda ~ this * theta^2 as theta -> 0; > 0 is string unstable."""
    f_h, f_dv, f_v, f_hb = (float(s) for s in slopes)
    if f_v == 0:
        return math.nan
    l1 = -(f_h + f_hb) / f_v
    return -(l1 * l1 - (f_h - f_hb) / 2 - f_dv * l1) / f_v


def wilson_ward_margin(slopes) -> float:
    """F_h - F_v^2/2 + F_dv F_v: Wilson & Ward's string-instability margin of a law without h_back."""
    f_h, f_dv, f_v, _ = (float(s) for s in slopes)
    return f_h - f_v * f_v / 2 + f_dv * f_v


def _branch(slopes, theta: complex, near: complex) -> tuple[complex, complex, complex]:
    """(lambda, lambda', lambda'') at theta on the root nearest ``near`` (implicit derivatives of
    lambda^2 - b lambda - c = 0)."""
    f_h, f_dv, f_v, f_hb = slopes
    z = cmath.exp(1j * theta)
    b, db, d2b = f_v + f_dv * (z - 1), 1j * f_dv * z, -f_dv * z
    c = f_h * (z - 1) + f_hb * (1 - 1 / z)
    dc, d2c = 1j * f_h * z + 1j * f_hb / z, -f_h * z + f_hb / z
    root = complex(np.sqrt(b * b + 4 * c))
    lam = min((0.5 * (b + root), 0.5 * (b - root)), key=lambda x: abs(x - near))
    den = 2 * lam - b
    d1 = (db * lam + dc) / den
    d2 = (d2b * lam + 2 * db * d1 + d2c - 2 * d1 * d1) / den
    return lam, d1, d2


def ray_growth(slopes, c: float) -> float:
    """sigma(c): the growth rate of a localised disturbance along n = c t (module docstring).

    The min-max over exponential weights on a grid gives the saddle's neighbourhood; Newton's method on
    lambda'(theta) + i c = 0 then finds it to rounding. Where Newton does not settle on a saddle whose
    value agrees with the grid's (a far or degenerate saddle), the grid value stands."""
    lam_a, lam_b = roots(slopes, _THETAS[None, :] + 1j * _KAPPAS[:, None])
    growth = np.maximum(lam_a.real, lam_b.real)
    best = np.argmax(growth, axis=1)
    minmax = growth[np.arange(len(_KAPPAS)), best] - _KAPPAS * c
    k = int(np.argmin(minmax))
    estimate = float(minmax[k])
    if k in (0, len(_KAPPAS) - 1):
        return estimate  # no interior minimum: the disturbance does not reach this ray (a very negative rate)
    theta = complex(_THETAS[best[k]], _KAPPAS[k])
    lam_a, lam_b = roots(slopes, theta)
    near = complex(lam_a) if lam_a.real >= lam_b.real else complex(lam_b)
    for _ in range(40):
        try:
            lam, d1, d2 = _branch(slopes, theta, near)
        except (OverflowError, ZeroDivisionError):
            break  # Newton ran off to a far saddle
        if d2 == 0 or not (cmath.isfinite(lam) and cmath.isfinite(d1) and cmath.isfinite(d2)):
            break
        if abs(d1 + 1j * c) < 1e-13 * (1 + abs(c)):
            value = (lam + 1j * c * theta).real
            spacing = float(np.max(np.abs(np.diff(_KAPPAS[k - 1:k + 2]))))
            # the saddle the grid pointed at (the grid's value is within its resolution of it, either side: the
            # real-theta maximum is read on a grid too)
            if abs(estimate - value) < 4 * spacing * (1 + abs(c)):
                return float(value)
            break
        theta, near = theta - (d1 + 1j * c) / d2, lam
    return estimate


def most_unstable(slopes, n_theta: int = 512) -> tuple[float, float, float]:
    """(theta_m, max growth, group velocity c_g = -d Im lambda / d theta) of the most unstable real mode."""
    theta = np.linspace(0.0, np.pi, n_theta + 1)[1:]
    lam_a, lam_b = roots(slopes, theta)
    growth = np.maximum(lam_a.real, lam_b.real)
    i = int(np.argmax(growth))
    near = complex(lam_a[i]) if lam_a[i].real >= lam_b[i].real else complex(lam_b[i])
    _, d1, _ = _branch(slopes, complex(theta[i]), near)
    return float(theta[i]), float(growth[i]), float(-d1.imag)

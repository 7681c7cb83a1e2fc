"""The steady travelling waves of any law on the ring, as one discretised system: residual and exact Jacobian.

A ring of N cars with mean headway h carries a wave that travels at s cars per unit time against the
traffic when x_n(t) = n h + u t + X(n + s t), X periodic with period N (u the cars' mean speed). Then
h_n = h + X(y+1) - X(y), v_n = u + s X'(y), dv_n = s (X'(y+1) - X'(y)), h_(n-1) = h + X(y) - X(y-1)
at y = n + s t, and x_n'' = F(h_n, dv_n, v_n, h_(n-1)) becomes the advance-delay equation

    s^2 X''(y) = F(h + X(y+1) - X(y), s (X'(y+1) - X'(y)), u + s X'(y), h + X(y) - X(y-1)),

which the per-site kernels of the generated module (``acceleration``, ``acceleration_slopes``) evaluate at
every grid point. X is sampled at p points per car (the shifts y +- 1 are index shifts; X', X'' spectral,
:func:`runtime.traffic.travelling.wavenumbers`). With the unknowns (X, s, u) the m + 2 equations are the
residual at every point, mean(X) = 0 (a common shift of all cars changes nothing) and a phase condition
(orthogonality to the translation of a reference profile). For the U, V law F = a (U(h) V(h_back) - v)
the headway profile f(y) = X(y+1) - X(y) solves exactly the equation of :mod:`runtime.traffic.travelling`
(differencing the equation above), so the two paths give the same wave.

The Newton iteration is :func:`runtime.traffic.continuation._newton` (LU with chord steps, shared with the
traffic continuation); the derivative in the control parameter (for continuation) is a central difference
of the ``acceleration`` kernel, the only one the generated module does not differentiate.
"""

from __future__ import annotations

import math

import numpy as np

from ..core.bound import parameter_values
from ..traffic.travelling import wavenumbers


def law_values(mod, **overrides: float) -> tuple[float, ...]:
    """The parameter tuple (PARAMETERS order) a plain or bound law module stands for, some values replaced."""
    plain = getattr(mod, "__plain_module__", mod)
    names = list(plain.PARAMETERS)
    values = dict(zip(names, parameter_values(mod), strict=True))
    unknown = set(overrides) - set(names)
    if unknown:
        raise KeyError(f"not parameters of {plain.MODEL.get('name')}: {sorted(unknown)}")
    values.update({k: float(x) for k, x in overrides.items()})
    return tuple(values[n] for n in names)


def headway_to_positions(f: np.ndarray, p: int) -> np.ndarray:
    """X with X(y+1) - X(y) = f(y), mean 0 (Fourier: X^_k (e^(i k) - 1) = f^_k; the modes with e^(i k) = 1,
    which a headway profile cannot have, are dropped)."""
    m = len(f)
    k = 2 * np.pi * np.fft.fftfreq(m, d=1.0 / p)
    factor = np.exp(1j * k) - 1.0
    spec = np.fft.fft(f)
    out = np.zeros(m, dtype=complex)
    keep = np.abs(factor) > 1e-9
    out[keep] = spec[keep] / factor[keep]
    return np.real(np.fft.ifft(out))


class LawRing:
    """The advance-delay equation of the module docstring on N cars, p points per car, mean headway h."""

    def __init__(self, mod, n_cars: int, p: int, h: float) -> None:
        plain = getattr(mod, "__plain_module__", mod)
        self.mod, self.n_cars, self.p, self.h = mod, int(n_cars), int(p), float(h)
        self.m = m = self.n_cars * self.p
        self.k, self.k_odd = wavenumbers(m, p)
        idx = np.arange(m)
        self.ahead, self.behind = (idx + p) % m, (idx - p) % m
        self._acc = np.vectorize(plain.acceleration, otypes=[float])
        self._slopes = np.vectorize(plain.acceleration_slopes, otypes=[float] * 4)
        self.control = getattr(plain, "CONTROL", None)
        self.names = list(plain.PARAMETERS)

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """The dense first and second derivative matrices (per car), built once."""
        if not hasattr(self, "_d12"):
            eye_hat = np.fft.fft(np.eye(self.m), axis=0)
            self._d12 = (np.real(np.fft.ifft(1j * self.k_odd[:, None] * eye_hat, axis=0)),
                         np.real(np.fft.ifft(-(self.k[:, None] ** 2) * eye_hat, axis=0)))
        return self._d12

    def d1(self, x: np.ndarray) -> np.ndarray:
        return np.real(np.fft.ifft(1j * self.k_odd * np.fft.fft(x)))

    def d2(self, x: np.ndarray) -> np.ndarray:
        return np.real(np.fft.ifft(-(self.k**2) * np.fft.fft(x)))

    def arguments(self, X: np.ndarray, s: float, u: float, h: float | None = None) -> tuple[np.ndarray, ...]:
        """(h_n, dv_n, v_n, h_(n-1)) at every grid point (mean headway h, default the ring's)."""
        h = self.h if h is None else h
        dX = self.d1(X)
        return (h + X[self.ahead] - X, s * (dX[self.ahead] - dX), u + s * dX, h + X - X[self.behind])

    def headways(self, X: np.ndarray) -> np.ndarray:
        """The headway deviation profile f(y) = X(y+1) - X(y)."""
        return X[self.ahead] - X

    def residual(self, X: np.ndarray, s: float, u: float, values: tuple[float, ...], h: float | None = None) -> np.ndarray:
        # a Newton trial may step outside the law's domain (a headway below its singular one): the residual is
        # then not finite and Newton refuses the step or fails with its own message, without numpy's warning
        with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
            return s * s * self.d2(X) - self._acc(*self.arguments(X, s, u, h), *values)

    def jacobian(self, X: np.ndarray, s: float, u: float, values: tuple[float, ...], h: float | None = None):
        """(d residual/d X as an m x m matrix, d/ds, d/du) exactly, from acceleration_slopes."""
        return self.jacobian_h(X, s, u, values, h)[:3]

    def jacobian_h(self, X: np.ndarray, s: float, u: float, values: tuple[float, ...], h: float | None = None):
        """:meth:`jacobian` and d residual/d h (the mean headway enters h_n and h_(n-1): -(F_h + F_hb))."""
        ahead, behind, rows = self.ahead, self.behind, np.arange(self.m)
        args = self.arguments(X, s, u, h)
        f_h, f_dv, f_v, f_hb = self._slopes(*args, *values)
        d1, d2 = self.matrices()
        jac = s * s * d2
        jac[rows, ahead] -= f_h
        jac[rows, rows] += f_h - f_hb
        jac[rows, behind] += f_hb
        jac -= (s * f_dv)[:, None] * (d1[ahead] - d1) + (s * f_v)[:, None] * d1
        dX = self.d1(X)
        d_s = 2 * s * self.d2(X) - f_dv * (dX[ahead] - dX) - f_v * dX
        return jac, d_s, -f_v, -(f_h + f_hb)

    def d_control(self, X: np.ndarray, s: float, u: float, values: tuple[float, ...], h: float | None = None
                  ) -> np.ndarray:
        """d residual / d(control) by a central difference of the acceleration kernel (relative step 1e-6)."""
        i = self.names.index(self.control)
        step = 1e-6 * max(abs(values[i]), 1e-3)
        up, down = list(values), list(values)
        up[i] += step
        down[i] -= step
        args = self.arguments(X, s, u, h)
        return -(self._acc(*args, *up) - self._acc(*args, *down)) / (2 * step)


class WaveEquations:
    """The square system in y = (X, s, u) for one reference profile (phase) at fixed parameter values."""

    def __init__(self, ring: LawRing, x_ref: np.ndarray) -> None:
        self.ring, self.x_ref = ring, np.asarray(x_ref, dtype=float)
        self.phase = ring.d1(self.x_ref)

    @property
    def size(self) -> int:
        return self.ring.m + 2

    def split(self, y: np.ndarray) -> tuple[np.ndarray, float, float]:
        m = self.ring.m
        return y[:m], float(y[m]), float(y[m + 1])

    def value(self, y: np.ndarray, values: tuple[float, ...]) -> np.ndarray:
        X, s, u = self.split(y)
        return np.concatenate([self.ring.residual(X, s, u, values), [X.mean(), self.phase @ (X - self.x_ref)]])

    def jacobian(self, y: np.ndarray, values: tuple[float, ...]) -> np.ndarray:
        X, s, u = self.split(y)
        m = self.ring.m
        jx, d_s, d_u = self.ring.jacobian(X, s, u, values)
        jac = np.zeros((m + 2, m + 2))
        jac[:m, :m] = jx
        jac[:m, m] = d_s
        jac[:m, m + 1] = d_u
        jac[m, :m] = 1.0 / m
        jac[m + 1, :m] = self.phase
        return jac

    def d_control(self, y: np.ndarray, values: tuple[float, ...]) -> np.ndarray:
        X, s, u = self.split(y)
        return np.append(self.ring.d_control(X, s, u, values), [0.0, 0.0])


def residual_norm(eq: WaveEquations, y: np.ndarray, values: tuple[float, ...]) -> float:
    """max |residual| of the advance-delay equation (without the mean and phase rows)."""
    return float(np.max(np.abs(eq.value(y, values)[: eq.ring.m])))


def is_finite_state(X: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(X))) and math.isfinite(float(np.max(np.abs(X))))

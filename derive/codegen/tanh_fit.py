"""The minimax rational behind the vectorisable ``_tanh`` of the generated modules.

After range reduction (see :func:`derive.codegen.tanh.tanh_source`) tanh is needed only on
|w| <= ln2/4. There ``tanh(w) ~ w P(w^2) / Q(w^2)`` with P and Q quadratics, the
coefficients chosen by the Remez exchange algorithm to minimise the maximum *relative*
error. The best (2,2) rational is accurate to 4.9e-18 (0.04 ulp), so the kernel's error
is all rounding; a (1,2) or (2,1) rational is 1e4 times worse, and one more coefficient
(the continued-fraction [5/4] Pade approximant, say) costs a multiply-add per tanh for
accuracy that rounding would swamp anyway.

``derive.codegen.tanh`` carries the coefficients as literals, so generation does not depend on the
convergence of this fit; ``tests/test_generated.py`` re-runs :func:`fit` and checks that
they agree. ``python -m derive.codegen.tanh_fit`` prints them.
"""

from __future__ import annotations

import mpmath

#: The fitted interval is ln2/4 widened by 0.1%: the reduction rounds 2|x|/ln2 to an
#: integer in floating point, so |w| can exceed ln2/4 by a few ulp.
WIDTH = mpmath.log(2) / 4 * mpmath.mpf("1.001")


def _ratio(u: mpmath.mpf) -> mpmath.mpf:
    """tanh(w)/w as a function of u = w^2 (1 at u = 0)."""
    if u == 0:
        return mpmath.mpf(1)
    w = mpmath.sqrt(u)
    return mpmath.tanh(w) / w


def _levelled(points, m: int, n: int):
    """Coefficients p0..pm, q1..qn (q0 = 1) and level E with P/Q = ratio (1 + (-1)^i E) at the points."""
    size = m + n + 1

    def coefficients(level):
        rows, rhs = [], []
        for i, u in enumerate(points):
            target = _ratio(u) * (1 + (-1) ** i * level)
            rows.append([u**j for j in range(m + 1)] + [-target * u**j for j in range(1, n + 1)])
            rhs.append(target)
        solution = mpmath.lu_solve(mpmath.matrix(rows[:size]), mpmath.matrix(rhs[:size]))
        last = sum(rows[size][j] * solution[j] for j in range(size)) - rhs[size]
        return [solution[j] for j in range(size)], last

    level = mpmath.findroot(lambda e: coefficients(e)[1], mpmath.mpf("1e-17"))
    return coefficients(level)[0], level


def _peak(f, lo: mpmath.mpf, hi: mpmath.mpf) -> mpmath.mpf:
    """Where |f| is largest in [lo, hi] (golden-section search; f has one extremum there)."""
    ratio = (mpmath.sqrt(5) - 1) / 2
    for _ in range(60):
        a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        if abs(f(a)) > abs(f(b)):
            hi = b
        else:
            lo = a
    return (lo + hi) / 2


def fit(m: int = 2, n: int = 2, grid: int = 400, dps: int = 40):
    """(P, Q, max relative error) of the minimax rational of type (m, n) in w^2 on |w| <= WIDTH.

    P and Q are coefficient lists from the constant term up, with Q[0] = 1.
    """
    with mpmath.workdps(dps):
        top = WIDTH**2
        size = m + n + 2
        points = [top * (1 - mpmath.cos(mpmath.pi * i / (size - 1))) / 2 for i in range(size)]
        samples = [top * mpmath.mpf(k) / grid for k in range(grid + 1)]
        for _ in range(40):
            coeffs, _level = _levelled(points, m, n)
            p, q = coeffs[: m + 1], [mpmath.mpf(1), *coeffs[m + 1:]]

            def error(u, p=p, q=q):
                return mpmath.polyval(p[::-1], u) / mpmath.polyval(q[::-1], u) / _ratio(u) - 1

            values = [error(u) for u in samples]
            # the new reference: the largest |error| in each run of one sign
            runs: list[int] = []
            for k, value in enumerate(values):
                if runs and mpmath.sign(value) == mpmath.sign(values[runs[-1]]):
                    if abs(value) > abs(values[runs[-1]]):
                        runs[-1] = k
                else:
                    runs.append(k)
            while len(runs) > size:  # drop the smaller end extremum
                runs.pop(0 if abs(values[runs[0]]) < abs(values[runs[-1]]) else -1)
            if len(runs) < size:
                break
            new = [_peak(error, samples[max(k - 1, 0)], samples[min(k + 1, grid)]) if 0 < k < grid else samples[k]
                   for k in runs]
            converged = max(abs(a - b) for a, b in zip(new, points, strict=True)) <= top * mpmath.mpf(10) ** (-dps // 2)
            points = new
            if converged:
                break
        return p, q, max(abs(v) for v in values)


if __name__ == "__main__":
    P, Q, err = fit()
    print("P:", [mpmath.nstr(c, 25) for c in P])
    print("Q:", [mpmath.nstr(c, 25) for c in Q])
    print("max relative error:", mpmath.nstr(err, 3))

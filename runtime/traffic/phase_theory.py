"""The theory the phase diagram reads of a model, for a traffic module or a law module.

The binodal, spinodal and fundamental diagram (:mod:`runtime.traffic.binodal`, ``spinodal``,
``fundamental``) are computed on the exact lattice through :mod:`runtime.traffic.continuation`, which
takes the waves of either family. What they read of the model's theory differs: a traffic module
(eq. rOV2) has A_C, H_C, the flux U V and ``growth_rate(theta, a, h)``; a law module (runtime.law, any
x_n'' = F(h, dv, v, h_back), issue 19) has CONTROL_C, H_C, ``equilibrium_speed(h, p..)`` and
``growth_rate(theta, h, p..)``, and the kink constants (AMPLITUDE, ``coexistence_curve``) only where
its reduction is mKdV. Here, "a" is the drag of the U, V family or the value of the law's control
parameter (the law's other parameters as its module is bound). The jams lie on the side of a_c where the
uniform flow near h_c is unstable: a < a_c for the drag and for a law whose flow destabilises as its
control decreases (CONTROL_SIDE = +1, unstable where a < a_n(h), eq. neutral), a > a_c for a law whose flow
destabilises as its control grows (CONTROL_SIDE = -1, e.g. a relaxation time tau). :func:`control_side`,
:func:`drag_at`, :func:`eps_of` and :func:`beyond` carry that side, so the rest of the phase diagram is
written once for both.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

from ..core.errors import UsageError
from .continuation import is_law


def check_model(mod) -> None:
    """Refuse a law the phase diagram cannot take, in one line naming what is missing."""
    if not is_law(mod):
        return
    from ..families import LAW_ANALYSIS
    from ..law.stepper import check_family

    check_family(mod, "phase-diagram", LAW_ANALYSIS)
    if not math.isfinite(float(getattr(mod, "CONTROL_C", math.nan))):
        why = getattr(mod, "CRITICAL_REASON", None) or "CONTROL_C is missing or nan"
        raise UsageError(f"{mod.MODEL.get('name')}: phase-diagram follows the jams from the law's critical point, and "
                         f"the law has none ({why}); its stability map (python -m runtime stability-map) still runs")


def control_side(mod) -> int:
    """+1 where the uniform flow destabilises as a decreases (the drag of the U, V family; a law's CONTROL_SIDE +1),
    -1 where it destabilises as the law's control grows (CONTROL_SIDE -1; :func:`runtime.law.frame.control_side`)."""
    if not is_law(mod):
        return 1
    from ..law.frame import control_side as law_side

    return law_side(mod)


def past_critical(side: int) -> str:
    """Where the unstable side lies from the critical control: 'below' for side +1, 'above' for -1."""
    return "below" if side == 1 else "above"


def drag_at(mod, eps: float) -> float:
    """The drag (control value) eps into the unstable side: a_c (1 - side eps^2), the frame of the kink constants,
    computed as the travelling waves compute it (runtime.law.frame.control_at; runtime.traffic.travelling)."""
    if is_law(mod):
        from ..law.frame import control_at

        return control_at(mod, eps)
    return critical_drag(mod) * (1 - eps**2)


def check_unstable_side(mod, values, what: str) -> None:
    """Refuse drags (control values) that do not lie beyond a_c on the unstable side, in one line (``what`` names
    where they came from): there the uniform flow near h_c is stable and no jam branches off it."""
    a_c = critical_drag(mod)
    stable = [float(a) for a in values if not beyond(mod, float(a), a_c)]
    if stable:
        where, c = past_critical(control_side(mod)), control_name(mod)
        raise UsageError(f"{mod.MODEL['name']}: phase-diagram's jams lie {where} {c}_c = {a_c:.6g}, where the uniform "
                         f"flow near h_c is unstable; got {', '.join(f'{a:g}' for a in stable)} ({what}) on the stable side")


def check_eps(mod, eps_values) -> None:
    """Refuse near-critical eps outside (0, 1) in one line (eps = 0 is the critical point itself: no jam)."""
    bad = [e for e in eps_values if isinstance(e, bool) or not (isinstance(e, numbers.Real) and 0 < e < 1)]
    if bad:
        raise UsageError(f"{mod.MODEL['name']}: phase-diagram's near-critical check needs 0 < eps < 1 (eps = 0 is the "
                         f"critical point itself, where no jam is), got {', '.join(repr(e) for e in bad)}")


def eps_of(mod, a: float) -> float:
    """eps of a = a_c (1 - side eps^2) (:func:`drag_at`); a ValueError for an a on the stable side of a_c."""
    return math.sqrt(control_side(mod) * (1.0 - a / critical_drag(mod)))


def beyond(mod, a: float, b: float) -> bool:
    """True where the drag (control value) a lies further into the unstable side than b."""
    return control_side(mod) * (b - a) > 0


def unstable_first(mod, values) -> list[float]:
    """The values ordered from the critical point into the unstable side (descending a for side +1)."""
    return sorted((float(a) for a in values), key=lambda a: -control_side(mod) * a)


def relative_drag(mod, fraction: float) -> float:
    """The drag at ``fraction`` of a_c on the unstable side: fraction a_c for side +1, a_c / fraction for side -1
    (the same fraction of the critical rate 1 / tau_c for a relaxation time tau)."""
    a_c = critical_drag(mod)
    return fraction * a_c if control_side(mod) == 1 else a_c / fraction


def critical_drag(mod) -> float:
    """a_c of a traffic module, CONTROL_C of a law."""
    return float(mod.CONTROL_C if is_law(mod) else mod.A_C)


def control_name(mod) -> str:
    """The name of the parameter the phase diagram varies: a, or the law's CONTROL."""
    return str(mod.CONTROL) if is_law(mod) else "a"


def law_values(mod, a: float | None = None) -> tuple[float, ...]:
    """A law's parameter values (PARAMETERS order) as bound, the control at a (if given)."""
    from ..law.lattice import law_values as values

    return values(mod) if a is None else values(mod, **{mod.CONTROL: float(a)})


def plain_kernel(mod, name: str):
    """A kernel of the plain module (its parameters as explicit trailing arguments)."""
    return getattr(getattr(mod, "__plain_module__", mod), name)


def has_kink_theory(mod) -> bool:
    """True where eq. (coex) applies: every traffic module, a law whose reduction is mKdV."""
    return not is_law(mod) or (getattr(mod, "REDUCTION", None) == "mKdV" and hasattr(mod, "AMPLITUDE"))


def growth_at(mod, a: float, h: float, theta: float) -> float:
    """Re sigma_+(theta), eq. (sigmapm), of the uniform flow of headway h at drag (control value) a."""
    if is_law(mod):
        return float(np.real(plain_kernel(mod, "growth_rate")(theta, h, *law_values(mod, a))))
    return float(mod.growth_rate(theta, a, h).real)


def flow_speed(mod, h, a: float | None = None):
    """Speed of the cars in the uniform flow of headway h: w(h) = U(h) V(h) (a law: V_e(h) at control a)."""
    if is_law(mod):
        values = law_values(mod, a)
        speed = plain_kernel(mod, "equilibrium_speed")
        return np.vectorize(lambda x: speed(x, *values), otypes=[float])(np.asarray(h, dtype=float))
    u, v = np.vectorize(mod.site, otypes=[float, float])(np.asarray(h, dtype=float))
    return u * v


def headway_floor(mod) -> float:
    """The smallest headway the model's uniform flow has (a law's H_MIN; 0 for a traffic model)."""
    return float(getattr(mod, "H_MIN", 0.0) or 0.0) if is_law(mod) else 0.0


def equilibrium_floor(mod, a: float, h_hi: float) -> float:
    """The smallest headway (to 1e-12 h_hi) in (headway_floor, h_hi] where the uniform flow at drag (control) a
    has a finite speed: a law's H_MIN is where F is singular, and its equilibrium may start above it (the IDM's
    V_e exists for h >= l + s0, not down to l). h_hi itself must have a finite speed."""
    if not is_law(mod):
        return headway_floor(mod)

    def finite(h: float) -> bool:
        return math.isfinite(float(flow_speed(mod, h, a)))

    lo, hi = headway_floor(mod), float(h_hi)
    if finite(lo + 1e-12 * hi):
        return lo
    while hi - lo > 1e-12 * h_hi:  # bisection on finiteness (the boundary is not a sign change)
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if finite(mid) else (mid, hi)
    return hi


def headway_scale(mod) -> float:
    """The model's unit of headway for margins and grids: 1 for a traffic model (scaled variables), H_C for a law."""
    return float(mod.H_C) if is_law(mod) else 1.0

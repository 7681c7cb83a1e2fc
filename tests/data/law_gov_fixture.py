"""TEST FIXTURE, written by hand: the paper's model (generated/gov_paper.py) written as a law, F = a (U(h) V(h_back) - v).

A stand-in for a generated law module of the U, V form (not derive's output): its ``acceleration``
calls gov_paper's own compiled U and V, so the law stepper and the traffic stepper integrate the same
model with the same function values, and their runs must agree to round-off. The control parameter is
the drag a (default: gov_paper's A_C).
"""

from pathlib import Path

from numba import njit

from runtime.core.loader import load_generated

_GOV = load_generated(Path(__file__).resolve().parents[2] / "generated" / "gov_paper.py")
_U, _V, _SLOPES = _GOV.U, _GOV.V, _GOV.site_slopes
FAST = _GOV.FAST  # the fast-math flags the rendered stepper imports from its module (gov_paper's own)

MODEL = {"name": "law_gov_fixture", "family": "law", "source": "tests/data/law_gov_fixture.py (hand-written fixture)",
         "sha256": "hand-written test fixture (not derived)",
         "parameters": {"a": _GOV.A_C}, "control": "a"}
PARAMETERS = dict(MODEL["parameters"])
PARAMETER_RANGES = {}
CONTROL = "a"
FAST = {"nsz", "arcp", "contract", "afn"}  # derive's fast-math flags (the runtime's stepper imports them)
CONTROL_C = _GOV.A_C
CONTROL_SIDE = 1  # the uniform flow destabilises as a decreases (derive emits it for every law)
H_C = _GOV.H_C
H_MIN = 0.0


@njit(cache=True)
def acceleration(h, dv, v, h_back, p_a):
    return p_a * (_U(h) * _V(h_back) - v)


@njit(cache=True)
def acceleration_slopes(h, dv, v, h_back, p_a):
    du, _ = _SLOPES(h)
    _, dv_back = _SLOPES(h_back)
    return p_a * du * _V(h_back), 0.0, -p_a, p_a * _U(h) * dv_back


@njit(cache=True)
def equilibrium_speed(h, p_a):
    return _U(h) * _V(h)

"""numpy's PCG64 stream in four interleaved lanes, for the uniform noise of the noisy stepper.

numba draws ``Generator.uniform`` one value at a time through the bit generator's next_double,
a serial chain: each 128-bit LCG step s' = M s + inc needs the previous one (~2 ns per value).
The stream is the same when lane j holds the state of draw j mod 4 and jumps four draws at a
time, s -> A s + C with A = M^4 and C = inc (1 + M + M^2 + M^3) mod 2^128: four independent
chains the CPU overlaps (~1.3 ns per value). :func:`pcg64_lanes` packs a Generator's state into
that form and :func:`restore_pcg64` writes the advanced state back, so the Generator goes on
exactly as if it had drawn the values itself (numpy: PCG64 outputs XSL-RR of the state after
each step, next_double = (out >> 11) 2^-53). The compiled half (the lane jump and the output
function) is in runtime/granular/stepper.py.in.
"""

from __future__ import annotations

import numpy as np

MULTIPLIER = 0x2360ED051FC65DA44385DF649FCCF645  # PCG_DEFAULT_MULTIPLIER_128 of numpy's pcg64.h
LANES = 4
_MOD = 1 << 128
_LOW = (1 << 64) - 1


def _split(x: int) -> list[int]:
    return [x >> 64, x & _LOW]


def pcg64_lanes(generator: np.random.Generator) -> np.ndarray:
    """The generator's state as four lanes for its next four draws.

    Parameters
    ----------
    generator : numpy.random.Generator
        The Generator a run draws its noise from.

    Returns
    -------
    numpy.ndarray
        uint64, [A, C, s_1 .. s_4] as (hi, lo) pairs (12 values); empty when the bit generator
        is not numpy's PCG64 (the loop then draws through the generator itself).
    """
    if type(generator.bit_generator) is not np.random.PCG64:
        return np.empty(0, dtype=np.uint64)
    state = generator.bit_generator.state["state"]
    s, inc = state["state"], state["inc"]
    a = pow(MULTIPLIER, LANES, _MOD)
    c = inc * sum(pow(MULTIPLIER, j, _MOD) for j in range(LANES)) % _MOD
    words = _split(a) + _split(c)
    for _ in range(LANES):
        s = (MULTIPLIER * s + inc) % _MOD
        words += _split(s)
    return np.array(words, dtype=np.uint64)


def restore_pcg64(generator: np.random.Generator, lanes: np.ndarray) -> None:
    """Set the generator's state to the one after the draws the lanes made (nothing for empty lanes).

    Parameters
    ----------
    generator : numpy.random.Generator
        The Generator :func:`pcg64_lanes` read.
    lanes : numpy.ndarray
        Its lanes after the loop (lane 0 holds the state of the next draw, one step ahead).
    """
    if lanes.size == 0:
        return
    full = generator.bit_generator.state
    inc = full["state"]["inc"]
    nxt = (int(lanes[4]) << 64) | int(lanes[5])
    full["state"]["state"] = (nxt - inc) * pow(MULTIPLIER, -1, _MOD) % _MOD
    generator.bit_generator.state = full

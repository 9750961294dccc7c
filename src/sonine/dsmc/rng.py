r"""Random numbers for the DSMC kernels: xoshiro256++ seeded from a SeedSequence.

The kernels draw raw 64-bit words from a private xoshiro256++ stream
(Blackman & Vigna, "Scrambled linear pseudorandom number generators",
ACM TOMS 47, 2021; period 2^256 - 1, passes BigCrush).  Its 256-bit state is
four uint64 words taken from ``numpy.random.SeedSequence.generate_state``, so
every run is reproducible from its seed and independent streams come from
independent seed sequences (``SeedSequence.spawn``); there is no global state.
The initial velocities come from a separate numpy ``Generator`` (PCG64) seeded
from further words of the same seed sequence.

One 64-bit word per candidate pair
----------------------------------
For a candidate pair the fast backend needs two distinct indices and one
uniform acceptance variate.  All three come from one word ``w``:

    w * N       = i * 2^64 + r1,     i  = floor(w N / 2^64)         in [0, N)
    r1 * (N-1)  = j' * 2^64 + r2,    j' = floor(r1 (N-1) / 2^64)    in [0, N-1)
    j = j' + (j' >= i),              u  = r2 / 2^64                  in [0, 1)

(multiply-shift range reduction, D. Lemire, ACM TOMACS 29, 2019).  The low
half of each product is again uniform, on a lattice of spacing N resp.
N(N-1), and independent of the index it leaves behind.  The non-uniformity of
i and j is below N / 2^64 (< 1e-12 for any memory-sized N); u has resolution
N(N-1)/2^64 (5e-10 at N = 1e5, 5e-8 at N = 1e6), far below anything a
collision probability is sensitive to.
"""

from __future__ import annotations

import numpy as np

from sonine._jit import njit

__all__ = ["draw_u64", "mul_index", "next_u64", "seed_words", "to_unit", "xoshiro_state"]

_MASK32 = np.uint64(0xFFFFFFFF)
_S11 = np.uint64(11)
_S17 = np.uint64(17)
_S23 = np.uint64(23)
_S32 = np.uint64(32)
_S41 = np.uint64(41)
_S45 = np.uint64(45)
_S19 = np.uint64(19)
_INV53 = 1.0 / 9007199254740992.0  # 2^-53


def seed_words(seed_sequence: np.random.SeedSequence, n: int) -> np.ndarray:
    """``n`` uint64 words from a seed sequence (does not mutate it)."""
    return seed_sequence.generate_state(n, dtype=np.uint64)


def xoshiro_state(words) -> np.ndarray:
    """A xoshiro256++ state (uint64[4]) from four words; an all-zero state is replaced."""
    state = np.array(words, dtype=np.uint64).reshape(4).copy()
    if not state.any():
        state[0] = np.uint64(0x9E3779B97F4A7C15)
    return state


@njit(inline="always")
def next_u64(s0, s1, s2, s3):
    """One xoshiro256++ step: returns (word, s0, s1, s2, s3)."""
    t = s0 + s3
    result = ((t << _S23) | (t >> _S41)) + s0
    t = s1 << _S17
    s2 ^= s0
    s3 ^= s1
    s1 ^= s2
    s0 ^= s3
    s2 ^= t
    s3 = (s3 << _S45) | (s3 >> _S19)
    return result, s0, s1, s2, s3


@njit(inline="always")
def mul_index(w, n):
    """Multiply-shift: (floor(w n / 2^64), w n mod 2^64) for uint64 w and n < 2^32."""
    hi_w = w >> _S32
    lo_w = w & _MASK32
    cross = hi_w * n + ((lo_w * n) >> _S32)
    return cross >> _S32, w * n


@njit(inline="always")
def to_unit(w):
    """A uint64 word as a double in [0, 1) with 53 random bits."""
    return np.float64(w >> _S11) * _INV53


@njit(inline="always")
def save_state(state, s0, s1, s2, s3):
    """Write the four xoshiro256** words a kernel advanced in registers back into ``state``."""
    state[0] = s0
    state[1] = s1
    state[2] = s2
    state[3] = s3


@njit
def draw_u64(state, out):
    """Fill ``out`` (uint64) with successive words of the stream ``state`` (advanced in place)."""
    s0, s1, s2, s3 = state[0], state[1], state[2], state[3]
    for k in range(out.shape[0]):
        w, s0, s1, s2, s3 = next_u64(s0, s1, s2, s3)
        out[k] = w
    save_state(state, s0, s1, s2, s3)

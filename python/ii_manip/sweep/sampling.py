"""Counter-based random numbers: the inputs of sample ``i`` depend on ``(seed, i)`` only.

The generator is Philox4x32-10 (Salmon, Moraes, Dror, Shaw, "Parallel random numbers: as easy as
1, 2, 3", SC'11), evaluated vectorised in numpy: the 128-bit counter is
``(i mod 2**32, i div 2**32, stream, block)`` and the 64-bit key is the seed. Because nothing
is sequential, any chunking of the sample indices, in any order, on any worker, reproduces the
same values, and drawing 10^6 samples costs a few vectorised passes rather than 10^6 generator
constructions.

Each sample gets six uniforms per input (θ, x(0), θ̂(0)): three Philox blocks of four 32-bit
words, two words per 53-bit double.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .distributions import THETA_HAT0_MODES, UNIFORMS_PER_SAMPLE, Distribution

__all__ = ["philox4x32", "uniforms", "sample_inputs", "STREAMS", "MAX_SEED"]

_M0 = np.uint64(0xD2511F53)
_M1 = np.uint64(0xCD9E8D57)
_W0 = 0x9E3779B9
_W1 = 0xBB67AE85
_MASK32 = np.uint64(0xFFFFFFFF)
_SHIFT32 = np.uint64(32)

#: Philox stream number of each sweep input; fixed forever, since it defines the samples.
STREAMS = {"theta": 0, "x0": 1, "theta_hat0": 2}
MAX_SEED = 2**64 - 1


def philox4x32(counter: np.ndarray, key: tuple[int, int], rounds: int = 10) -> np.ndarray:
    """Philox4x32 bijection applied to many counters.

    Parameters
    ----------
    counter : (4, n) array of uint32 words (c0, c1, c2, c3)
    key : (k0, k1), 32-bit words
    rounds : number of rounds (10 is the standard, crush-resistant choice)

    Returns
    -------
    (4, n) uint32 array of output words.
    """
    # 32x32 -> 64-bit products are exact in uint64, which gives mulhi/mullo without 128-bit ints.
    c0, c1, c2, c3 = (np.asarray(w, dtype=np.uint64) for w in counter)
    k0, k1 = int(key[0]) & 0xFFFFFFFF, int(key[1]) & 0xFFFFFFFF
    for _ in range(rounds):
        p0 = c0 * _M0
        p1 = c2 * _M1
        hi0, lo0 = p0 >> _SHIFT32, p0 & _MASK32
        hi1, lo1 = p1 >> _SHIFT32, p1 & _MASK32
        c0, c1, c2, c3 = hi1 ^ c1 ^ np.uint64(k0), lo1, hi0 ^ c3 ^ np.uint64(k1), lo0
        k0 = (k0 + _W0) & 0xFFFFFFFF
        k1 = (k1 + _W1) & 0xFFFFFFFF
    return np.stack([c0, c1, c2, c3]).astype(np.uint32)


def _check_seed(seed: int) -> int:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an integer, got {type(seed).__name__}")
    seed = int(seed)
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be in [0, 2**64), got {seed}")
    return seed


def uniforms(seed: int, indices: np.ndarray, stream: int) -> np.ndarray:
    """Six uniforms in [0, 1) per sample index, for one input stream.

    Parameters
    ----------
    seed : int in [0, 2**64)
    indices : (n,) non-negative integer sample indices
    stream : input number (see :data:`STREAMS`)

    Returns
    -------
    (n, 6) float64 array; row ``r`` depends only on ``(seed, indices[r], stream)``.
    """
    seed = _check_seed(seed)
    idx = np.asarray(indices, dtype=np.uint64).reshape(-1)
    n = idx.size
    key = (seed & 0xFFFFFFFF, seed >> 32)
    lo = idx & _MASK32
    hi = idx >> _SHIFT32
    blocks = []
    for block in range(UNIFORMS_PER_SAMPLE // 2):
        counter = (lo, hi, np.full(n, stream, np.uint64), np.full(n, block, np.uint64))
        blocks.append(philox4x32(counter, key).astype(np.uint64))
    words = np.concatenate(blocks, axis=0)  # (12, n): two words per double
    a = words[0::2] >> np.uint64(5)  # 27 bits
    b = words[1::2] >> np.uint64(6)  # 26 bits
    # (a * 2^26 + b) / 2^53: the 53-bit construction, exact in float64 and < 1.
    u = (a * np.uint64(1 << 26) + b).astype(np.float64) * (1.0 / 9007199254740992.0)
    return np.ascontiguousarray(u.T)


def sample_inputs(
    seed: int,
    indices: np.ndarray,
    theta: Distribution,
    x0: Distribution,
    theta_hat0: Distribution | str,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inputs (θ, x(0), θ̂(0)) of the given sample indices, each of shape (n, 3).

    ``theta_hat0`` may be a distribution or one of :data:`THETA_HAT0_MODES`: ``"zero"`` or
    ``"theta3_known"`` (θ̂(0) = (0, 0, θ3) of the same sample).
    """
    idx = np.asarray(indices, dtype=np.int64).reshape(-1)
    if idx.size and idx.min() < 0:
        raise ValueError("sample indices must be non-negative")
    th = theta.transform(uniforms(seed, idx, STREAMS["theta"]))
    x = x0.transform(uniforms(seed, idx, STREAMS["x0"]))
    if isinstance(theta_hat0, str):
        if theta_hat0 not in THETA_HAT0_MODES:
            raise ValueError(f"theta_hat0 mode must be one of {THETA_HAT0_MODES}")
        th_hat = np.zeros_like(th)
        if theta_hat0 == "theta3_known":
            th_hat[:, 2] = th[:, 2]
    else:
        th_hat = theta_hat0.transform(uniforms(seed, idx, STREAMS["theta_hat0"]))
    return th, x, th_hat


def describe_sampler() -> dict[str, Any]:
    """Identification of the sampling scheme, stored in manifests."""
    return {
        "generator": "philox4x32-10",
        "counter": "(i_lo, i_hi, stream, block)",
        "streams": STREAMS,
    }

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
    words = np.array([np.asarray(w, dtype=np.uint64) for w in counter], dtype=np.uint64)
    return _philox_inplace(words, key, rounds).astype(np.uint32)


def _philox_inplace(words: np.ndarray, key: tuple[int, int], rounds: int = 10) -> np.ndarray:
    """Philox4x32 on a (4, n) uint64 array of 32-bit words, overwriting and returning it.

    The 32x32 -> 64-bit products are exact in uint64, which gives mulhi and mullo without
    128-bit integers. Every operation writes into a preallocated buffer: a chunk of a sweep
    draws a few thousand counters, where allocations would cost as much as the arithmetic.
    """
    c0, c1, c2, c3 = words
    p0 = np.empty_like(c0)
    p1 = np.empty_like(c0)
    k0, k1 = int(key[0]) & 0xFFFFFFFF, int(key[1]) & 0xFFFFFFFF
    for _ in range(rounds):
        np.multiply(c0, _M0, out=p0)
        np.multiply(c2, _M1, out=p1)
        # c0' = hi(p1) ^ c1 ^ k0, c2' = hi(p0) ^ c3 ^ k1, c1' = lo(p1), c3' = lo(p0).
        np.right_shift(p1, _SHIFT32, out=c0)
        np.bitwise_xor(c0, c1, out=c0)
        np.bitwise_xor(c0, np.uint64(k0), out=c0)
        np.right_shift(p0, _SHIFT32, out=c2)
        np.bitwise_xor(c2, c3, out=c2)
        np.bitwise_xor(c2, np.uint64(k1), out=c2)
        np.bitwise_and(p1, _MASK32, out=c1)
        np.bitwise_and(p0, _MASK32, out=c3)
        k0 = (k0 + _W0) & 0xFFFFFFFF
        k1 = (k1 + _W1) & 0xFFFFFFFF
    return words


def _check_seed(seed: int) -> int:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"seed must be an integer, got {type(seed).__name__}")
    seed = int(seed)
    if not 0 <= seed <= MAX_SEED:
        raise ValueError(f"seed must be in [0, 2**64), got {seed}")
    return seed


def _uniform_streams(seed: int, indices: np.ndarray, streams: tuple[int, ...]) -> np.ndarray:
    """Six uniforms per sample index for several streams, from one Philox pass.

    Returns a (len(streams), n, 6) float64 array; ``[s, r]`` depends only on
    ``(seed, indices[r], streams[s])``.
    """
    seed = _check_seed(seed)
    idx = np.asarray(indices, dtype=np.uint64).reshape(-1)
    n = idx.size
    n_blocks = UNIFORMS_PER_SAMPLE // 2
    # Counter words of every (stream, block, sample), in that order along the last axis.
    words = np.empty((4, len(streams), n_blocks, n), dtype=np.uint64)
    np.bitwise_and(idx, _MASK32, out=words[0])
    np.right_shift(idx, _SHIFT32, out=words[1])
    words[2] = np.asarray(streams, dtype=np.uint64)[:, None, None]
    words[3] = np.arange(n_blocks, dtype=np.uint64)[None, :, None]
    _philox_inplace(words.reshape(4, -1), (seed & 0xFFFFFFFF, seed >> 32))
    # Two words per double: (w0, w1) and (w2, w3) of each block, 27 and 26 bits of them.
    a = words[0::2] >> np.uint64(5)
    b = words[1::2] >> np.uint64(6)
    # (a * 2^26 + b) / 2^53: the 53-bit construction, exact in float64 and < 1.
    u = (a * np.uint64(1 << 26) + b).astype(np.float64) * (1.0 / 9007199254740992.0)
    # u[j, s, block, r] is uniform number 2 * block + j of sample r in stream s.
    return u.transpose(1, 3, 2, 0).reshape(len(streams), n, UNIFORMS_PER_SAMPLE)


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
    return _uniform_streams(seed, indices, (int(stream),))[0]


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
    seed = _check_seed(seed)
    mode = isinstance(theta_hat0, str)
    if mode and theta_hat0 not in THETA_HAT0_MODES:
        raise ValueError(f"theta_hat0 mode must be one of {THETA_HAT0_MODES}")
    names = ("theta", "x0") if mode else ("theta", "x0", "theta_hat0")
    u = _uniform_streams(seed, idx, tuple(STREAMS[k] for k in names))
    th = theta.transform(u[0])
    x = x0.transform(u[1])
    if mode:
        th_hat = np.zeros_like(th)
        if theta_hat0 == "theta3_known":
            th_hat[:, 2] = th[:, 2]
    else:
        th_hat = theta_hat0.transform(u[2])
    return th, x, th_hat


def describe_sampler() -> dict[str, Any]:
    """Identification of the sampling scheme, stored in manifests."""
    return {
        "generator": "philox4x32-10",
        "counter": "(i_lo, i_hi, stream, block)",
        "streams": STREAMS,
    }

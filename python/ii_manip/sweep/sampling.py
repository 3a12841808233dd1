"""Counter-based random numbers: the inputs of sample ``i`` depend on ``(seed, i)`` only.

The generator is Philox4x32-10 (Salmon, Moraes, Dror, Shaw, "Parallel random numbers: as easy as
1, 2, 3", SC'11), evaluated vectorised in numpy: the 128-bit counter is
``(i mod 2**32, i div 2**32, stream, block)`` and the 64-bit key is the seed. Because nothing
is sequential, any chunking of the sample indices, in any order, on any worker, reproduces the
same values, and drawing 10^6 samples costs a few vectorised passes rather than 10^6 generator
constructions.

Each sample gets two uniforms per component of each input: one Philox block of four 32-bit
words per component, two words per 53-bit double. Every input has a stream of its own
(:data:`STREAMS`), so the conditions a sweep may add (plant factors, input bound, disturbance)
are drawn from counters that θ, x(0) and θ̂(0) never use, and adding them leaves those draws
exactly as they were.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .distributions import THETA_HAT0_MODES, UNIFORMS_PER_SAMPLE, Distribution

__all__ = [
    "philox4x32",
    "uniforms",
    "sample_inputs",
    "sample_conditions",
    "STREAMS",
    "CONDITION_STREAMS",
    "MAX_SEED",
]

_M0 = np.uint64(0xD2511F53)
_M1 = np.uint64(0xCD9E8D57)
_W0 = 0x9E3779B9
_W1 = 0xBB67AE85
_MASK32 = np.uint64(0xFFFFFFFF)
_SHIFT32 = np.uint64(32)

#: Philox stream number of each sweep input; fixed forever, since it defines the samples.
STREAMS = {"theta": 0, "x0": 1, "theta_hat0": 2}
#: Streams of the optional conditions, also fixed forever; a sweep's sampler description lists
#: those it uses, so that the configuration of a sweep without them is what it always was.
CONDITION_STREAMS = {"plant_factor": 3, "u_max": 4, "disturbance": 5}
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


def _uniform_blocks(
    seed: int, indices: np.ndarray, streams: tuple[tuple[int, int], ...]
) -> list[np.ndarray]:
    """Uniforms of several streams from one Philox pass.

    ``streams`` holds ``(stream, blocks)`` pairs; stream ``s`` gets ``2 * blocks`` uniforms per
    sample, from the counters ``(i_lo, i_hi, s, 0 .. blocks - 1)``. Returns one
    (n, 2 * blocks) float64 array per pair; row ``r`` depends only on
    ``(seed, indices[r], s)``.
    """
    seed = _check_seed(seed)
    idx = np.asarray(indices, dtype=np.uint64).reshape(-1)
    n = idx.size
    total = sum(blocks for _, blocks in streams)
    # Counter words of every (stream, block, sample), in that order along the last axis.
    words = np.empty((4, total, n), dtype=np.uint64)
    np.bitwise_and(idx, _MASK32, out=words[0])
    np.right_shift(idx, _SHIFT32, out=words[1])
    words[2] = np.repeat(
        np.asarray([s for s, _ in streams], dtype=np.uint64),
        [blocks for _, blocks in streams],
    )[:, None]
    words[3] = np.concatenate(
        [np.arange(blocks, dtype=np.uint64) for _, blocks in streams] or [np.empty(0, np.uint64)]
    )[:, None]
    _philox_inplace(words.reshape(4, -1), (seed & 0xFFFFFFFF, seed >> 32))
    # Two words per double: (w0, w1) and (w2, w3) of each block, 27 and 26 bits of them.
    a = words[0::2] >> np.uint64(5)
    b = words[1::2] >> np.uint64(6)
    # (a * 2^26 + b) / 2^53: the 53-bit construction, exact in float64 and < 1.
    u = (a * np.uint64(1 << 26) + b).astype(np.float64) * (1.0 / 9007199254740992.0)
    # u[j, block, r] is uniform number 2 * block + j (within its stream) of sample r.
    out = []
    start = 0
    for _, blocks in streams:
        part = u[:, start : start + blocks]
        out.append(part.transpose(2, 1, 0).reshape(n, 2 * blocks))
        start += blocks
    return out


def _uniform_streams(seed: int, indices: np.ndarray, streams: tuple[int, ...]) -> np.ndarray:
    """Six uniforms per sample index for several streams, from one Philox pass.

    Returns a (len(streams), n, 6) float64 array; ``[s, r]`` depends only on
    ``(seed, indices[r], streams[s])``.
    """
    n_blocks = UNIFORMS_PER_SAMPLE // 2
    parts = _uniform_blocks(seed, indices, tuple((int(s), n_blocks) for s in streams))
    n = np.asarray(indices).size
    return np.stack(parts) if parts else np.empty((0, n, UNIFORMS_PER_SAMPLE))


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
    th, x, th_hat, _ = sample_all(seed, indices, theta, x0, theta_hat0, {})
    return th, x, th_hat


def sample_conditions(
    seed: int, indices: np.ndarray, conditions: dict[str, Distribution | float]
) -> dict[str, np.ndarray]:
    """The optional conditions of the given sample indices.

    Parameters
    ----------
    seed : int in [0, 2**64)
    indices : (n,) non-negative sample indices
    conditions : ``{name: law}`` for names of :data:`CONDITION_STREAMS`: a distribution of 6
        factors for ``"plant_factor"``, of 3 components for ``"disturbance"``, of 1 component
        or a number (a constant bound, ``inf`` allowed) for ``"u_max"``

    Returns
    -------
    dict
        ``{name: values}``: (n, 6) plant factors, (n,) input bounds, (n, 3) (d0, d1, ω) rows;
        row ``r`` depends only on ``(seed, indices[r])``.
    """
    return sample_all(seed, indices, None, None, None, conditions)[3]


def sample_all(
    seed: int,
    indices: np.ndarray,
    theta: Distribution | None,
    x0: Distribution | None,
    theta_hat0: Distribution | str | None,
    conditions: dict[str, Distribution | float],
) -> tuple[Any, Any, Any, dict[str, np.ndarray]]:
    """θ, x(0), θ̂(0) (None where the distribution is None) and conditions, in one pass."""
    idx = np.asarray(indices, dtype=np.int64).reshape(-1)
    if idx.size and idx.min() < 0:
        raise ValueError("sample indices must be non-negative")
    seed = _check_seed(seed)
    mode = isinstance(theta_hat0, str)
    if mode and theta_hat0 not in THETA_HAT0_MODES:
        raise ValueError(f"theta_hat0 mode must be one of {THETA_HAT0_MODES}")
    for name in conditions:
        if name not in CONDITION_STREAMS:
            known = tuple(CONDITION_STREAMS)
            raise ValueError(f"unknown condition {name!r}, expected one of {known}")
    laws: dict[str, Distribution] = {}
    for name, law in (("theta", theta), ("x0", x0), ("theta_hat0", theta_hat0)):
        if isinstance(law, Distribution):
            laws[name] = law
    for name, cond_law in conditions.items():
        if isinstance(cond_law, Distribution):
            laws[name] = cond_law
    streams = {**STREAMS, **CONDITION_STREAMS}
    draws = _uniform_blocks(seed, idx, tuple((streams[k], d.size) for k, d in laws.items()))
    values = {k: d.transform(u) for (k, d), u in zip(laws.items(), draws)}
    th = values.get("theta")
    th_hat = values.get("theta_hat0")
    if mode:
        if th is None:
            raise ValueError("theta_hat0 mode needs the theta distribution")
        th_hat = np.zeros_like(th)
        if theta_hat0 == "theta3_known":
            th_hat[:, 2] = th[:, 2]
    out: dict[str, np.ndarray] = {}
    for name, cond_law in conditions.items():
        if isinstance(cond_law, Distribution):
            out[name] = values[name][:, 0] if name == "u_max" else values[name]
        else:
            out[name] = np.full(idx.size, float(cond_law))
    return th, values.get("x0"), th_hat, out


def describe_sampler(conditions: tuple[str, ...] = ()) -> dict[str, Any]:
    """Identification of the sampling scheme, stored in manifests.

    The streams of the given conditions are listed after those of θ, x(0) and θ̂(0); without
    conditions the description is the one sweeps have always stored.
    """
    return {
        "generator": "philox4x32-10",
        "counter": "(i_lo, i_hi, stream, block)",
        "streams": {**STREAMS, **{k: CONDITION_STREAMS[k] for k in conditions}},
    }

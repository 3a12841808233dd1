"""The configuration of a sweep as one JSON-able dict, and the objects it stands for.

Everything that can change a result row is in the configuration (and so in the manifest and in
the tasks sent to workers): sample count, seed, controllers, input distributions, chunk layout
and every ``batch_sim`` option. Settings that cannot change a row (thread count, executor,
progress display, output directory) are not.

The optional conditions (``plant_factor``, ``u_max``, ``disturbance``) appear as entries of
their own only when they are given, so the configuration, and its digest, of a sweep without
them is the one such a sweep always had: directories written before the conditions existed
resume.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import numbers
from typing import Any

import numpy as np

from .._validate import CONTROLLERS, METHODS
from ..controllers import REGISTRY
from ..names import PLANT_FIELDS
from ..params import PlantParams
from ..solver import DEFAULT, DEFAULT_T_FINAL
from .distributions import (
    Distribution,
    as_distribution,
    distribution_from_dict,
    distribution_to_config,
)
from .sampling import CONDITION_STREAMS, _check_seed, describe_sampler
from .stored import _gains_config, _plain

__all__ = [
    "FORMAT",
    "BATCH_OPTIONS",
    "build_config",
    "config_hash",
    "decode_inputs",
    "batch_kwargs",
    "condition_kwargs",
    "decode_conditions",
    "conditions_config",
    "default_chunk_size",
    "config_differences",
    "PLANT_FIELDS",
    "CONDITIONS",
]

FORMAT = "ii_manip.sweep/1"

#: batch_sim keyword options a sweep forwards, with batch_sim's defaults (see the API contract).
BATCH_OPTIONS: dict[str, Any] = {"t_final": DEFAULT_T_FINAL, **DEFAULT.options()}
#: Options accepted and passed through but not part of the configuration (no effect on rows).
RUNTIME_OPTIONS = ("num_threads",)
#: The optional conditions of a sweep, in the order of their configuration entries and columns.
CONDITIONS = tuple(CONDITION_STREAMS)


def default_chunk_size(n: int) -> int:
    """Chunk size used when none is given: about 50 chunks, each 256..2000 samples.

    Large enough that one ``batch_sim`` call keeps every lane of every core busy: the core
    runs rows eight (or four) at a time, and a small batch leaves lanes idle while its slowest
    rows finish (backstepping cost 1.4x the CPU time per row in chunks of 500 as in chunks of
    2000). Small enough for regular progress updates, a bounded loss on a crash (a chunk of
    2000 is a fraction of a second of work) and enough tasks to spread over Dask workers.
    """
    return int(min(2000, max(256, -(-n // 50))))


def _plain_option(key: str, value: Any) -> Any:
    """An option value as JSON sees it: numpy and other number types become int or float.

    ``batch_sim`` accepts numpy scalars and Fractions for its float options, so a sweep must
    too; the values go into the JSON configuration, which takes only built-in numbers. Only
    exact conversions are made for ``max_steps`` (integers), so that a float there is still
    refused by ``batch_sim`` as it would be in a direct call.
    """
    try:
        if isinstance(value, (bool, np.bool_, int, float, str)) or value is None:
            pass
        elif isinstance(value, (np.integer, numbers.Integral)):
            value = int(value)
        elif key != "max_steps" and isinstance(value, numbers.Real):
            value = float(value)  # a Fraction beyond the float64 range overflows here
        return _plain(value)
    except (TypeError, ValueError, OverflowError):
        raise TypeError(
            f"{key}: expected a number (or a string/None where allowed), got {type(value).__name__}"
        ) from None


def _controller_names(controllers: Any) -> tuple[Any, ...]:
    """``controllers`` as a tuple, with a TypeError naming the argument if it is no sequence."""
    if isinstance(controllers, str):
        return (controllers,)
    try:
        return tuple(controllers)
    except TypeError:
        raise TypeError(
            "controllers must be a controller name or a sequence of names, "
            f"got {type(controllers).__name__}"
        ) from None


def build_config(
    n: int,
    *,
    controllers: Any,
    theta: Any,
    x0: Any,
    theta_hat0: Any,
    seed: int,
    chunk_size: int | None,
    plant: Any = None,
    gains: Any = None,
    plant_factor: Any = None,
    u_max: Any = None,
    disturbance: Any = None,
    **options: Any,
) -> dict[str, Any]:
    """Validate the arguments of :func:`ii_manip.sweep` and return the configuration dict."""
    n = _positive_int("n", n)
    controllers = _controller_names(controllers)
    if not controllers:
        raise ValueError("controllers must name at least one controller")
    for c in controllers:
        if c not in CONTROLLERS:
            raise ValueError(
                f"controllers: unknown controller {c!r}, expected one of {CONTROLLERS}"
            )
    if len(set(controllers)) != len(controllers):
        raise ValueError(f"controllers: duplicates in {controllers}")
    if chunk_size is None:
        chunk_size = default_chunk_size(n)
    chunk_size = _positive_int("chunk_size", chunk_size)
    for key in options:
        if key not in BATCH_OPTIONS:
            if key in ("t_eval",):
                raise TypeError(
                    "t_eval is not a sweep option: sweeps keep per-sample summaries; "
                    "use replay() for trajectories"
                )
            raise TypeError(f"unexpected keyword argument {key!r}")
    opts = dict(BATCH_OPTIONS)
    opts.update({key: _plain_option(key, value) for key, value in options.items()})
    if opts["method"] not in METHODS:
        raise ValueError(f"method must be one of {METHODS}, got {opts['method']!r}")
    if plant is not None and not isinstance(plant, PlantParams):
        raise TypeError(f"plant must be a PlantParams or None, got {type(plant).__name__}")
    opts["plant"] = None if plant is None else _plain(dataclasses.asdict(plant))
    opts["gains"] = _gains_config(controllers, gains)
    conditions = conditions_config(plant_factor=plant_factor, u_max=u_max, disturbance=disturbance)
    sampled = tuple(k for k, v in conditions.items() if isinstance(v, dict))
    config = {
        "format": FORMAT,
        "n": n,
        "seed": _check_seed(seed),
        "controllers": list(controllers),
        "theta": distribution_to_config(as_distribution(theta, "theta")),
        "x0": distribution_to_config(as_distribution(x0, "x0")),
        "theta_hat0": distribution_to_config(
            as_distribution(theta_hat0, "theta_hat0", allow_modes=True)
        ),
        **conditions,
        "chunk_size": chunk_size,
        "sampler": describe_sampler(sampled),
        "options": opts,
    }
    return _plain(config)


def _u_max_config(u_max: Any) -> float | dict[str, Any]:
    """``u_max``: a positive number (``inf`` allowed) or a 1-component distribution > 0."""
    if isinstance(u_max, Distribution):
        if u_max.size != 1:
            raise ValueError(
                f"u_max: expected a Distribution of 1 component (e.g. Uniform([1.0], [5.0])), "
                f"got {u_max.size} components"
            )
        low = float(u_max.bounds()[0][0])
        if not low > 0.0:
            raise ValueError(
                f"u_max: the distribution can give {low!r}; the input bound must be positive"
            )
        return u_max.to_dict()
    if isinstance(u_max, (bool, np.bool_)) or not isinstance(u_max, numbers.Real):
        raise TypeError(
            "u_max must be a positive number (inf allowed), a 1-component Distribution or None, "
            f"got {type(u_max).__name__}"
        )
    try:
        value = float(u_max)
    except OverflowError:
        # An int (or Fraction) beyond the float64 range, e.g. 10**400.
        raise ValueError(
            f"u_max must be a float64 (inf allowed), got a {type(u_max).__name__} too large for one"
        ) from None
    if not value > 0.0:
        raise ValueError(f"u_max must be positive (inf allowed), got {value!r}")
    return value


def conditions_config(
    *, plant_factor: Any = None, u_max: Any = None, disturbance: Any = None
) -> dict[str, Any]:
    """Validate the optional conditions and return their configuration entries.

    Parameters
    ----------
    plant_factor : Distribution of 6 components, 6 numbers, or None
        Factors on the plant's (D, M, B, Km, H, N); the factors of D and M must stay positive
        over the distribution's whole range (:meth:`Distribution.bounds`).
    u_max : positive number (``inf`` allowed), Distribution of 1 positive component, or None
    disturbance : Distribution of 3 components, 3 numbers (d0, d1, ω), or None

    Returns
    -------
    dict
        Only the conditions that are not None: a distribution's dict, or the number of a
        constant ``u_max``.
    """
    out: dict[str, Any] = {}
    if plant_factor is not None:
        law = as_distribution(plant_factor, "plant_factor", size=len(PLANT_FIELDS))
        assert isinstance(law, Distribution)
        low = law.bounds()[0]
        for k, name in enumerate(PLANT_FIELDS[:2]):
            if not low[k] > 0.0:
                raise ValueError(
                    f"plant_factor: the factor of {name} can be {float(low[k])!r}; the factors "
                    "of D and M must stay positive"
                )
        out["plant_factor"] = law.to_dict()
    if u_max is not None:
        out["u_max"] = _u_max_config(u_max)
    if disturbance is not None:
        law = as_distribution(disturbance, "disturbance", size=3)
        assert isinstance(law, Distribution)
        out["disturbance"] = law.to_dict()
    return _plain(out)


def decode_conditions(config: dict[str, Any]) -> dict[str, Distribution | float]:
    """The conditions of a configuration: ``{name: distribution or constant u_max}``."""
    out: dict[str, Distribution | float] = {}
    for name in CONDITIONS:
        if name not in config:
            continue
        entry = config[name]
        if isinstance(entry, dict):
            law = distribution_from_dict(entry)
            assert isinstance(law, Distribution)
            out[name] = law
        else:
            out[name] = float(entry)
    return out


def plant_vector(config: dict[str, Any]) -> np.ndarray:
    """The nominal plant's (D, M, B, Km, H, N) of a configuration (defaults when None)."""
    plant = config["options"].get("plant")
    params = PlantParams() if plant is None else PlantParams(**plant)
    return np.array([getattr(params, name) for name in PLANT_FIELDS], dtype=np.float64)


def condition_kwargs(config: dict[str, Any], conditions: dict[str, np.ndarray]) -> dict[str, Any]:
    """Per-row ``batch_sim`` arguments of sampled conditions.

    ``plant_true`` is the nominal plant's parameters times the factors, row by row; ``u_max``
    and ``disturbance`` are passed as drawn.
    """
    kwargs: dict[str, Any] = {}
    if "plant_factor" in conditions:
        kwargs["plant_true"] = plant_vector(config) * conditions["plant_factor"]
    if "u_max" in conditions:
        kwargs["u_max"] = conditions["u_max"]
    if "disturbance" in conditions:
        kwargs["disturbance"] = conditions["disturbance"]
    return kwargs


def _positive_int(name: str, value: Any) -> int:
    """A Python or numpy integer >= 1, as an int (TypeError for other types)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral):
        raise TypeError(f"{name} must be a positive integer, got {type(value).__name__}")
    if value < 1:
        raise ValueError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def config_hash(config: dict[str, Any]) -> str:
    """Short digest of a configuration, stamped into every Parquet part."""
    text = json.dumps(config, sort_keys=True, allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def decode_inputs(config: dict[str, Any]) -> tuple[Distribution, Distribution, Distribution | str]:
    """The (θ, x(0), θ̂(0)) distributions of a configuration."""
    theta = distribution_from_dict(config["theta"])
    x0 = distribution_from_dict(config["x0"])
    theta_hat0 = distribution_from_dict(config["theta_hat0"])
    assert not isinstance(theta, str) and not isinstance(x0, str)
    return theta, x0, theta_hat0


def batch_kwargs(
    config: dict[str, Any],
    controller: str,
    indices: Any = None,
    *,
    conditions: dict[str, np.ndarray] | None = None,
) -> dict[str, Any]:
    """Keyword arguments of ``batch_sim`` for one controller of a configuration.

    Parameters
    ----------
    config : a sweep configuration
    controller : the controller
    indices : sample indices of the rows; needed when the configuration has conditions
        (``plant_factor``, ``u_max``, ``disturbance``), which then become per-row arrays
        ``plant_true``, ``u_max`` and ``disturbance``
    conditions : the rows' conditions as :func:`~ii_manip.sweep.sampling.sample_conditions`
        draws them (instead of ``indices``)
    """
    opts = dict(config["options"])
    plant = opts.pop("plant")
    gains = opts.pop("gains").get(controller)
    kwargs: dict[str, Any] = dict(opts)
    kwargs["controller"] = controller
    kwargs["plant"] = None if plant is None else PlantParams(**plant)
    # The gains classes turn the JSON lists of their tuple fields back into tuples.
    kwargs["gains"] = None if gains is None else REGISTRY[controller].gains(**gains)
    laws = decode_conditions(config)
    if laws:
        if conditions is None:
            if indices is None:
                raise ValueError(
                    f"indices: the configuration samples {', '.join(laws)} per row; "
                    "pass the sample indices of the rows"
                )
            from .sampling import sample_conditions

            conditions = sample_conditions(config["seed"], indices, laws)
        kwargs.update(condition_kwargs(config, conditions))
    return kwargs


def config_differences(
    stored: dict[str, Any], requested: dict[str, Any], prefix: str = ""
) -> list[str]:
    """Human-readable list of the entries where two configurations differ."""
    diffs: list[str] = []
    for key in sorted(set(stored) | set(requested)):
        a, b = stored.get(key, "<absent>"), requested.get(key, "<absent>")
        path = f"{prefix}{key}"
        if isinstance(a, dict) and isinstance(b, dict):
            diffs.extend(config_differences(a, b, prefix=path + "."))
        elif a != b:
            diffs.append(f"{path}: stored {a!r}, requested {b!r}")
    return diffs

"""What the robustness study runs: one cell per condition and theta3 mode, each a sweep per
controller entry (a law with its gains) over the default box, and the records of each cell."""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from ...params import IIExtGains
from ...status import Status
from ...sweep import sweep, wilson_interval
from ...sweep.config import BATCH_OPTIONS
from .conditions import (
    CONDITIONS,
    DEFAULT_N,
    ENTRIES,
    MODES,
    REFERENCE,
    REGULATION_BAND,
    SEED,
    STEP_FLOOR,
    Condition,
    Entry,
    mode_of,
)
from .verdict import evaluate

__all__ = ["CellResult", "run_cell", "regulated_mask", "record_of", "cell_records", "run_study"]


@dataclass(frozen=True)
class CellResult:
    """The sweeps of one cell, one per controller entry, with the same samples.

    Attributes
    ----------
    controllers : tuple of str
        The entries' keys, in the order run.
    outputs : Mapping
        ``outputs[key]``: the sweep's per-sample outputs of that entry.
    x0, theta, theta_hat0 : numpy.ndarray
        The samples' initial plant states, true parameters and initial estimates, each
        (n, 3) (the same for every entry).
    """

    controllers: tuple[str, ...]
    outputs: Mapping[str, Mapping[str, np.ndarray]]
    x0: np.ndarray
    theta: np.ndarray
    theta_hat0: np.ndarray


def run_cell(
    condition: Condition,
    mode: str,
    n: int,
    *,
    entries: Sequence[Entry] = ENTRIES,
    seed: int = SEED,
) -> CellResult:
    """The sweeps of one cell: `n` samples of the default box under `condition`.

    Each entry runs in a sweep of its own (with the same seed, so the same samples), with its
    gains and its law's floor on the step from :data:`STEP_FLOOR`.

    Parameters
    ----------
    condition : Condition
        The stress condition; its ``options`` go to :func:`ii_manip.sweep`.
    mode : str
        "known" (theta_hat(0) = (0, 0, theta3)) or "unknown" (theta_hat(0) = 0).
    n : int
        Number of samples.
    entries : sequence of Entry
        The controllers to run (default :data:`ENTRIES`).
    seed : int
        Sweep seed; the same for every cell, so the cells share their draws of theta and x0.

    Returns
    -------
    CellResult
    """
    _, theta_hat0, _ = mode_of(mode)
    outputs: dict[str, Mapping[str, np.ndarray]] = {}
    runs: dict[tuple[str, Any], Mapping[str, np.ndarray]] = {}
    x0 = theta = th0 = np.empty((0, 3))
    for e in entries:
        c = e.controller
        key = (c, _effective_gains(e.gains, condition))
        if key in runs:
            # the same law under this condition: its sweep, not a second run of it
            outputs[e.key] = runs[key]
            continue
        floor: dict[str, Any] = {"min_step": STEP_FLOOR[c]} if c in STEP_FLOOR else {}
        result = sweep(
            n,
            controllers=(c,),
            theta_hat0=theta_hat0,
            seed=seed,
            progress=False,
            gains=None if e.gains is None else {c: e.gains},
            **dict(condition.options),
            **floor,
        )
        outputs[e.key] = runs[key] = result.outputs[c]
        x0, theta, th0 = result.x0, result.theta, result.theta_hat0
    return CellResult(tuple(e.key for e in entries), outputs, x0, theta, th0)


def _effective_gains(gains: Any, condition: Condition) -> Any:
    """`gains` as they act under `condition` (None: the defaults): without a voltage limit
    "ii_ext"'s anti-windup changes no bit (tests/test_anti_windup.py), so its setting is
    dropped there and the law with it off is the law with it on."""
    if isinstance(gains, IIExtGains) and "u_max" not in condition.options:
        gains = dataclasses.replace(gains, anti_windup=True)
    return None if gains is None or gains == type(gains)() else gains


def regulated_mask(out: Mapping[str, np.ndarray], x0: np.ndarray) -> np.ndarray:
    """The runs that are regulated: status OK and |x1(t_final)| within the band of
    :data:`REGULATION_BAND` around zero, max(2 % of |x1(0)|, 1e-3 rad)."""
    fraction, floor = REGULATION_BAND
    ok = np.asarray(out["status"]) == int(Status.OK)
    x1_final = np.abs(np.asarray(out["state_final"])[:, 0])
    band = np.maximum(fraction * np.abs(np.asarray(x0)[:, 0]), floor)
    return ok & (x1_final <= band)


def record_of(out: Mapping[str, np.ndarray], x0: np.ndarray) -> dict[str, Any]:
    """The study's record of one entry in one cell, from its sweep's per-sample outputs `out`
    and the samples' initial states `x0`.

    Returns
    -------
    dict
        ``n``, ``ok`` (status OK), ``success_rate`` and its 95 % Wilson interval
        ``ci_low``/``ci_high``, ``regulated`` (OK and |x1(t_final)| within
        :data:`REGULATION_BAND`), ``regulated_rate`` and its interval
        ``regulated_low``/``regulated_high``, ``settled`` (OK and x1 ends in its band for
        good, the sweep's settling time), the count of every failure status (``failures``),
        and over the successful runs the medians of ``|x1(t_final)|`` and of the peak ``|u|``
        the plant received (None without any).
    """
    status = np.asarray(out["status"])
    n = int(status.size)
    ok_mask = status == int(Status.OK)
    ok = int(ok_mask.sum())
    low, high = wilson_interval(ok, n)
    regulated = int(np.count_nonzero(regulated_mask(out, x0)))
    reg_low, reg_high = wilson_interval(regulated, n)
    failures = {s.name: int(np.count_nonzero(status == int(s))) for s in Status if s != Status.OK}
    x1_final = np.abs(np.asarray(out["state_final"])[ok_mask, 0])
    u_peak = np.asarray(out["u_peak"])[ok_mask]
    u_peak = u_peak[np.isfinite(u_peak)]
    return {
        "n": n,
        "ok": ok,
        "success_rate": ok / n if n else None,
        "ci_low": low,
        "ci_high": high,
        "regulated": regulated,
        "regulated_rate": regulated / n if n else None,
        "regulated_low": reg_low,
        "regulated_high": reg_high,
        "settled": int(np.count_nonzero(ok_mask & np.isfinite(out["settling_time"]))),
        "failures": failures,
        "x1_final_median": float(np.median(x1_final)) if x1_final.size else None,
        "u_peak_median": float(np.median(u_peak)) if u_peak.size else None,
    }


def _paired(result: CellResult, a: str, b: str) -> dict[str, int]:
    """Samples where exactly one of `a`, `b` succeeds (the discordant pairs)."""
    ok_a = np.asarray(result.outputs[a]["status"]) == int(Status.OK)
    ok_b = np.asarray(result.outputs[b]["status"]) == int(Status.OK)
    return {"only_first": int(np.sum(ok_a & ~ok_b)), "only_second": int(np.sum(ok_b & ~ok_a))}


def cell_records(result: CellResult) -> dict[str, Any]:
    """Records of every entry of a cell, and the paired counts against bs."""
    controllers = tuple(result.controllers)
    return {
        "controllers": {c: record_of(result.outputs[c], result.x0) for c in controllers},
        "paired_vs_bs": {
            c: _paired(result, c, REFERENCE)
            for c in controllers
            if c != REFERENCE and REFERENCE in controllers
        },
    }


def _options_json(options: Mapping[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in options.items():
        if hasattr(value, "to_dict"):
            out[key] = value.to_dict()
        elif isinstance(value, (tuple, list)):
            out[key] = [float(v) for v in value]
        else:
            out[key] = float(value)
    return out


def _success_text() -> str:
    """What a success is, with the sweep's integrator settings (its defaults)."""
    opts = BATCH_OPTIONS
    budget = (
        "batch_sim's default step budget"
        if opts["max_steps"] is None
        else f"at most {opts['max_steps']} steps"
    )
    floors = ", ".join(f"{c}: steps >= {h:g} s" for c, h in STEP_FLOOR.items())
    return (
        f"status OK, i.e. reached t_final = {opts['t_final']:g} s without a state beyond "
        f"{opts['diverge_above']:g} in magnitude ({opts['method']}, rtol = {opts['rtol']:g}, "
        f"atol = {opts['atol']:g}, {budget}; {floors})"
    )


def _entry_json(e: Entry) -> dict[str, Any]:
    """An entry for ``metrics.json``: its gains in full, and those that differ from the
    defaults (``changed``)."""
    if e.gains is None:
        gains: dict[str, Any] | None = None
        changed: dict[str, Any] = {}
    else:
        gains = dataclasses.asdict(e.gains)
        defaults = dataclasses.asdict(type(e.gains)())
        changed = {k: v for k, v in gains.items() if v != defaults[k]}
    return {
        "key": e.key,
        "controller": e.controller,
        "gains": gains,
        "changed": changed,
        "description": e.description,
    }


def _regulated_text() -> str:
    fraction, floor = REGULATION_BAND
    return f"status OK and |x1(t_final)| <= max({100 * fraction:g} % of |x1(0)|, {floor:g} rad)"


def _run_cells(
    conditions: Sequence[Condition],
    n: int,
    entries: Sequence[Entry],
    seed: int,
    progress: bool,
) -> dict[str, dict[str, Any]]:
    """``cells[condition][mode]``: the records of every cell, one line per cell on stderr
    with `progress`."""
    cells: dict[str, dict[str, Any]] = {}
    for cond in conditions:
        cells[cond.key] = {}
        for mode, _, mode_title in MODES:
            t0 = time.perf_counter()
            result = run_cell(cond, mode, n, entries=entries, seed=seed)
            cells[cond.key][mode] = cell_records(result)
            if progress:
                print(
                    f"robustness: {cond.title}, {mode_title}: {time.perf_counter() - t0:.1f} s",
                    file=sys.stderr,
                    flush=True,
                )
    return cells


def run_study(
    n: int = DEFAULT_N,
    *,
    conditions: Sequence[Condition] = CONDITIONS,
    entries: Sequence[Entry] = ENTRIES,
    seed: int = SEED,
    progress: bool = False,
) -> dict[str, Any]:
    """Run every cell (condition x theta3 mode) and judge the paper's claim under each condition.

    Parameters
    ----------
    n : int
        Samples per cell (``ii-manip reproduce`` uses :data:`DEFAULT_N`).
    conditions : sequence of Condition
        The conditions (default :data:`CONDITIONS`).
    entries : sequence of Entry
        The controllers, laws with their gains (default :data:`ENTRIES`).
    seed : int
        Seed of every cell.
    progress : bool
        Print one line per finished cell on stderr.

    Returns
    -------
    dict
        JSON-ready: ``settings``, ``conditions``, ``modes``, ``cells``
        (``cells[condition][mode]`` as made by :func:`cell_records`), ``claims`` (from
        :func:`evaluate`) and ``elapsed_s``, the wall time of the study.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise ValueError(f"n: expected a positive integer, got {n!r}")
    started = time.perf_counter()
    cells = _run_cells(conditions, int(n), entries, seed, progress)
    study: dict[str, Any] = {
        "settings": {
            "n_per_cell": int(n),
            "seed": int(seed),
            "controllers": [e.key for e in entries],
            "entries": [_entry_json(e) for e in entries],
            "theta": "U[0, 0.3]^3",
            "x0": "(U[-1, 1], 0, 0)",
            "success": _success_text(),
            "regulated": _regulated_text(),
            "interval": "95 % Wilson score interval",
        },
        "conditions": [
            {
                "key": c.key,
                "title": c.title,
                "description": c.description,
                "options": _options_json(c.options),
            }
            for c in conditions
        ],
        "modes": [{"key": k, "theta_hat0": h, "title": t} for k, h, t in MODES],
        "cells": cells,
    }
    study["claims"] = evaluate(study)
    study["elapsed_s"] = time.perf_counter() - started
    return study

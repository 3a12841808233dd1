"""Benchmark ii_manip against the peers a user would pick instead, on one fixed workload.

Run from the repository root::

    python benches/run.py --n 10000 --repeats 3

Steps: build the workload (see ``workload.py``); integrate a random subset of it with scipy's
DOP853 at rtol 1e-10 as the accuracy reference, once for the "ii" loop and once for the
adaptive-backstepping ("bs") loop on the same rows; warm every method up (numba and JAX compile
here, untimed); time every method in ``--repeats`` rounds, round-robin so that drifts in machine
load hit all methods alike; check each method's final states and statuses against the
reference of its loop before its speed is reported; then measure ii_manip's thread scaling, the
fixed cost of one call and the output memory per trajectory, print the tables and write
``benches/RESULTS.md``.

The backstepping comparison (rows marked ", bs") is ii_manip's ``batch_sim(controller="bs")``
against the numba peer of ``peer_numba_bs.py`` (the SymPy-derived, CSE'd law), both
Dormand-Prince on ``--threads`` threads; ``--skip bs`` leaves it out, ``--skip numba`` leaves
out its numba row.

Nothing here uses BLAS, so BLAS tuning variables do not affect the figures; the runner sets
``OPENBLAS_NUM_THREADS=1`` (unless already set) only so that idle BLAS threads stay out of the
way.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime as dt
import os
import platform
import resource
import shlex
import statistics
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

# Nothing here calls BLAS; a single BLAS thread keeps OpenBLAS's idle worker threads (started
# when numpy and scipy load) from competing with the measured threads on a small machine.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import peer_numpy  # noqa: E402
import peer_scipy  # noqa: E402
import workload as wl  # noqa: E402

# A method passes the accuracy check when every status equals the reference's and the largest
# final-state error over rows that both finish is below this bound. The bounds catch a wrong
# peer, not rank accurate ones: on this workload RK4 at dt = 1e-3 is ~1e-11 off the reference and
# Dormand-Prince at rtol 1e-6 ~4e-7; the table reports the measured errors.
ACCURACY_GATE = {"rk4": 1e-8, "dopri5": 1e-4}
# The same for the "bs" loop. Its th3_hat is not excited once x is near 0 (nothing pulls it
# back), so the integration error it picked up on the way stays: at rtol 1e-6 every
# Dormand-Prince code here (ii_manip, numba, scipy's RK45) ends ~1.2e-4 off the reference in
# th3_hat on the 200 default rows (x itself ~1e-8). The gate is ten times that.
ACCURACY_GATE_BS = {"dopri5": 1e-3}

# "No worse than the peer" for the targets allows for last-bit differences between codes that
# run the same integrator.
ACCURACY_SLACK = 1.1

REF_SUBSET_SEED = 2024


@dataclasses.dataclass
class Method:
    """One row of the table."""

    name: str
    family: str  # "rk4" or "dopri5": which ii_manip row it is compared with
    threads: str
    run: Callable[[], wl.PeerResult]
    n_timed: int
    # Rows of this method's result that are the reference subset, in reference order.
    ref_rows: np.ndarray
    note: str = ""
    controller: str = "ii"  # the closed loop: "ii" or "bs" (its own reference and ii_manip row)
    times: list = dataclasses.field(default_factory=list)
    cpu_times: list = dataclasses.field(default_factory=list)  # process CPU s, all threads
    result: wl.PeerResult | None = None
    max_err: float = float("nan")
    status_agree: int = 0
    passed: bool = False

    @property
    def rates(self) -> list:
        return [self.n_timed / t for t in self.times]

    @property
    def rate(self) -> float:
        return statistics.median(self.rates)

    @property
    def key(self) -> tuple:
        """(controller, family): the ii_manip row this one is compared with."""
        return (self.controller, self.family)

    @property
    def gate(self) -> float:
        """The largest final-state error that passes the accuracy check."""
        return (ACCURACY_GATE if self.controller == "ii" else ACCURACY_GATE_BS)[self.family]


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _from_batch(res) -> wl.PeerResult:
    """ii_manip BatchResult -> PeerResult."""
    return wl.PeerResult(
        np.asarray(res.status),
        np.asarray(res.t_reached),
        np.asarray(res.state_final),
        np.asarray(res.n_steps),
        np.asarray(res.n_rhs),
    )


def _ii_runner(
    im, work: wl.Workload, method: str, threads: int | None, controller: str = "ii"
) -> Callable:
    opts = dict(
        controller=controller, t_final=wl.T_FINAL, method=method, diverge_above=wl.DIVERGE_ABOVE
    )
    if method == "rk4":
        opts["dt"] = wl.RK4_DT
    else:
        opts.update(rtol=wl.RTOL, atol=wl.ATOL)

    def run() -> wl.PeerResult:
        res = im.batch_sim(work.theta, work.x0, work.theta_hat0, num_threads=threads, **opts)
        return _from_batch(res)

    return run


def _check(m: Method, ref: wl.PeerResult) -> None:
    """Compare the method's reference rows with the reference; sets max_err and passed."""
    res = m.result
    st = res.status[m.ref_rows]
    agree = st == ref.status
    m.status_agree = int(agree.sum())
    both_ok = (st == wl.Status.OK) & (ref.status == wl.Status.OK)
    if both_ok.any():
        m.max_err = float(
            np.max(np.abs(res.state_final[m.ref_rows][both_ok] - ref.state_final[both_ok]))
        )
    else:
        m.max_err = 0.0
    m.passed = bool(agree.all()) and m.max_err <= m.gate


def _cpu_seconds() -> float:
    """CPU time of this process so far, user + system, summed over all its threads."""
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _fmt_rate(x: float) -> str:
    return f"{x:,.0f}" if x >= 100 else f"{x:,.1f}"


def _median_call_us(fn: Callable[[], object], calls: int) -> float:
    for _ in range(min(50, calls)):
        fn()
    samples = []
    for _ in range(calls):
        t0 = time.perf_counter_ns()
        fn()
        samples.append(time.perf_counter_ns() - t0)
    return statistics.median(samples) / 1e3


def main(argv: list | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=10_000, help="trajectories (default 10000)")
    parser.add_argument("--repeats", type=int, default=3, help="timed rounds per method")
    parser.add_argument(
        "--min-time",
        type=float,
        default=5.0,
        help="seconds of back-to-back calls per method in each round, every call a sample "
        "(default 5; a call longer than this is one sample)",
    )
    parser.add_argument(
        "--ref-n", type=int, default=200, help="size of the DOP853 reference subset (default 200)"
    )
    parser.add_argument(
        "--threads", type=int, default=os.cpu_count() or 1, help="threads for parallel methods"
    )
    parser.add_argument(
        "--skip",
        nargs="*",
        default=[],
        help="peers to leave out: scipy numpy numba jax, and bs for the backstepping comparison",
    )
    parser.add_argument("--fixed-calls", type=int, default=2000, help="calls for the fixed cost")
    parser.add_argument(
        "--output", type=Path, default=Path(__file__).resolve().parent / "RESULTS.md"
    )
    parser.add_argument("--no-write", action="store_true", help="print only, no RESULTS.md")
    args = parser.parse_args(argv)
    command = "python benches/run.py " + shlex.join(sys.argv[1:] if argv is None else argv)
    started = dt.datetime.now(dt.timezone.utc)
    load_start = _loadavg()
    threads = max(1, args.threads)

    work = wl.make_workload(args.n)
    ref_n = min(args.ref_n, args.n)
    ref_rows = np.sort(
        np.random.default_rng(REF_SUBSET_SEED).choice(args.n, size=ref_n, replace=False)
    )
    sub = work.subset(ref_rows)
    log = print
    log(f"workload: N={args.n}, reference subset of {ref_n} rows, threads={threads}")

    t0 = time.perf_counter()
    ref = peer_scipy.reference(sub)
    log(
        f"reference: scipy DOP853 rtol {peer_scipy.REFERENCE_RTOL:g} atol "
        f"{peer_scipy.REFERENCE_ATOL:g} on {ref_n} rows in {time.perf_counter() - t0:.1f} s, "
        f"statuses {np.bincount(ref.status, minlength=6).tolist()}"
    )
    refs = {"ii": ref}

    methods: list = []
    skipped: list = []
    bs_methods: list = []  # the backstepping comparison, listed after the "ii" rows

    try:
        import ii_manip as im

        for fam in ("rk4", "dopri5"):
            methods.append(
                Method(
                    f"ii_manip {fam}",
                    fam,
                    str(threads),
                    _ii_runner(im, work, fam, threads),
                    args.n,
                    ref_rows,
                )
            )
        scaling = {
            (fam, nt): Method(
                f"ii_manip {fam}", fam, str(nt), _ii_runner(im, work, fam, nt), args.n, ref_rows
            )
            for fam in ("rk4", "dopri5")
            for nt in (1, threads)
        }
        if "bs" not in args.skip:
            bs_methods.append(
                Method(
                    "ii_manip dopri5, bs",
                    "dopri5",
                    str(threads),
                    _ii_runner(im, work, "dopri5", threads, controller="bs"),
                    args.n,
                    ref_rows,
                    controller="bs",
                )
            )
    except ImportError as exc:
        im = None
        scaling = {}
        skipped.append(f"ii_manip: not importable ({exc}); ratios are not computed")

    if "numba" not in args.skip:
        try:
            import peer_numba

            peer_numba.warm_up()
            for fam, fn in (("rk4", peer_numba.rk4), ("dopri5", peer_numba.dopri5)):
                for nt in sorted({1, threads}):
                    methods.append(
                        Method(
                            f"numba {fam}",
                            fam,
                            str(nt),
                            (lambda fn=fn, nt=nt: fn(work, threads=nt)),
                            args.n,
                            ref_rows,
                        )
                    )
        except ImportError as exc:
            skipped.append(f"numba: not importable ({exc})")
    if "numba" not in args.skip and "bs" not in args.skip:
        try:
            import peer_numba_bs

            t0 = time.perf_counter()
            peer_numba_bs.warm_up()  # the first run on a machine generates and compiles the law
            log(f"numba bs peer ready in {time.perf_counter() - t0:.1f} s")
            bs_methods.append(
                Method(
                    "numba dopri5, bs",
                    "dopri5",
                    str(threads),
                    lambda: peer_numba_bs.dopri5(work, threads=threads),
                    args.n,
                    ref_rows,
                    controller="bs",
                )
            )
        except ImportError as exc:
            skipped.append(f"numba bs peer: not importable ({exc})")
    if "numpy" not in args.skip:
        methods.append(
            Method(
                "numpy rk4 (vectorised)", "rk4", "1", lambda: peer_numpy.rk4(work), args.n, ref_rows
            )
        )
    if "jax" not in args.skip:
        try:
            import peer_jax

            peer_jax.compile_for(args.n)
            methods.append(
                Method(
                    "jax+diffrax dopri5 (vmap)",
                    "dopri5",
                    "XLA",
                    lambda: peer_jax.dopri5(work),
                    args.n,
                    ref_rows,
                    note="XLA picks its own threads",
                )
            )
        except ImportError as exc:
            skipped.append(f"jax+diffrax: not importable ({exc})")
    if "scipy" not in args.skip:
        methods.append(
            Method(
                "scipy solve_ivp RK45 loop",
                "dopri5",
                "1",
                lambda: peer_scipy.solve(sub),
                ref_n,
                np.arange(ref_n),
                note=f"timed on the {ref_n} reference rows, rate = rows / time",
            )
        )
    methods.extend(bs_methods)
    for s in skipped:
        log("skipped: " + s)
    if bs_methods:
        t0 = time.perf_counter()
        refs["bs"] = peer_scipy.reference(sub, controller="bs")
        log(
            f"reference, bs loop: the same on the same rows in {time.perf_counter() - t0:.1f} s, "
            f"statuses {np.bincount(refs['bs'].status, minlength=6).tolist()}"
        )

    # Thread-scaling rows of ii_manip join the round robin; the main rows are the
    # threads=`threads` ones, so do not time those twice.
    timed = list(methods)
    for (_fam, nt), m in scaling.items():
        if nt != threads:
            timed.append(m)

    if im is not None:  # warm-up: thread pool start, first-touch costs
        small = wl.make_workload(4)
        for fam in ("rk4", "dopri5"):
            im.batch_sim(small.theta, small.x0, small.theta_hat0, method=fam, t_final=0.1)
        if bs_methods:
            im.batch_sim(small.theta, small.x0, small.theta_hat0, controller="bs", t_final=0.1)

    for rep in range(args.repeats):
        order = timed[rep % len(timed) :] + timed[: rep % len(timed)]
        for m in order:
            # Calls back to back for --min-time seconds: a call of 0.1 s is one sample of
            # many, so that a burst of other work on the machine moves the median less.
            slot = []
            while not slot or sum(slot) < args.min_time:
                c0 = _cpu_seconds()
                t0 = time.perf_counter()
                res = m.run()
                elapsed = time.perf_counter() - t0
                slot.append(elapsed)
                m.cpu_times.append(_cpu_seconds() - c0)
                if m.result is None:
                    m.result = res
                elif not (
                    np.array_equal(res.status, m.result.status)
                    and np.array_equal(res.state_final, m.result.state_final, equal_nan=True)
                ):
                    if "repeats differ" not in m.note:
                        m.note += "; repeats differ"
            m.times.extend(slot)
            log(
                f"  round {rep + 1}/{args.repeats}  {m.name:28s} threads={m.threads:>3s} "
                f"{len(slot):3d} calls, median {statistics.median(slot):8.3f} s  "
                f"{m.n_timed / statistics.median(slot):12,.1f} traj/s"
            )

    for m in timed:
        _check(m, refs[m.controller])

    # Thread scaling rows: the main rows (threads=`threads`) double as the many-thread rows.
    for fam, nt in list(scaling):
        if nt == threads:
            main_row = next(x for x in methods if x.name == f"ii_manip {fam}")
            scaling[(fam, nt)] = main_row

    # Keyed by (controller, family).
    ii_rate = {m.key: m.rate for m in methods if m.name.startswith("ii_manip") and m.passed}
    ii_err = {m.key: m.max_err for m in methods if m.name.startswith("ii_manip")}

    header = (
        "| method | threads | trajectories/s (median) | min-max | ii_manip speed-up "
        "| CPU us/traj | RHS evals/traj | steps/traj | max abs error of final state "
        "| statuses agree |"
    )
    lines = [header, "|" + "---|" * 10]
    for m in methods:
        res = m.result
        if m.passed:
            rate = _fmt_rate(m.rate)
            spread = f"{_fmt_rate(min(m.rates))}-{_fmt_rate(max(m.rates))}"
            speedup = f"{ii_rate[m.key] / m.rate:.2f}x" if m.key in ii_rate else "n/a"
        else:
            rate, spread, speedup = "FAILED CHECK", "-", "-"
        cpu_us = statistics.median(m.cpu_times) / m.n_timed * 1e6
        lines.append(
            f"| {m.name} | {m.threads} | {rate} | {spread} | {speedup} | {cpu_us:,.1f} "
            f"| {res.n_rhs.mean():,.0f} | {res.n_steps.mean():,.1f} | {m.max_err:.2e} "
            f"| {m.status_agree}/{ref_n} |"
        )
    table = "\n".join(lines)
    log("\n" + table)

    extra: list = _bs_section(bs_methods, threads, ref_n)
    targets: list = []
    if im is not None:
        # Thread scaling.
        extra.append("\n### Thread scaling of ii_manip (same workload, same run)\n")
        extra.append(
            "| method | 1 thread (traj/s) | "
            f"{threads} threads (traj/s) | speed-up | results bit-identical |"
        )
        extra.append("|---|---|---|---|---|")
        for fam in ("rk4", "dopri5"):
            one, many = scaling[(fam, 1)], scaling[(fam, threads)]
            same = np.array_equal(
                one.result.state_final, many.result.state_final, equal_nan=True
            ) and np.array_equal(one.result.status, many.result.status)
            extra.append(
                f"| {fam} | {_fmt_rate(one.rate)} | {_fmt_rate(many.rate)} | "
                f"{many.rate / one.rate:.2f}x | {'yes' if same else 'NO'} |"
            )
            targets.append(
                (
                    f"{threads} threads >= 1.8x one thread ({fam})",
                    many.rate / one.rate >= 1.8,
                    f"{many.rate / one.rate:.2f}x",
                )
            )

        # Fixed cost of one call.
        one_traj = wl.make_workload(1)
        extra.append("\n### Fixed cost of one call (N = 1, t_final = 1e-3)\n")
        extra.append(f"Median wall time over {args.fixed_calls} calls after warm-up.\n")
        extra.append("| call | median (us) |")
        extra.append("|---|---|")
        for fam in ("rk4", "dopri5"):
            us = _median_call_us(
                lambda fam=fam: im.batch_sim(
                    one_traj.theta, one_traj.x0, one_traj.theta_hat0, method=fam, t_final=1e-3
                ),
                args.fixed_calls,
            )
            extra.append(f"| ii_manip.batch_sim, {fam} | {us:.1f} |")
            targets.append(
                (f"fixed cost of one call under 20 us ({fam})", us < 20.0, f"{us:.1f} us")
            )
        if "numba" not in args.skip and "peer_numba" in sys.modules:
            pn = sys.modules["peer_numba"]
            for fam, fn in (("rk4", pn.rk4), ("dopri5", pn.dopri5)):
                us = _median_call_us(
                    # One row needs no worker thread; waking one costs a scheduler
                    # round trip, which on a busy machine can dominate the call.
                    lambda fn=fn: fn(one_traj, t_final=1e-3, threads=1),
                    min(args.fixed_calls, 500),
                )
                extra.append(f"| numba peer, {fam}, 1 thread (for comparison) | {us:.1f} |")

        # Memory of summary-only outputs.
        res = im.batch_sim(
            work.theta, work.x0, work.theta_hat0, method="dopri5", t_final=wl.T_FINAL
        )
        parts = []
        total = 0
        for f in dataclasses.fields(res):
            v = getattr(res, f.name)
            if isinstance(v, np.ndarray):
                total += v.nbytes
                parts.append(f"{f.name} {v.nbytes / len(res):g}")
        per_traj = total / len(res)
        extra.append("\n### Output memory of a summary-only batch (no t_eval)\n")
        extra.append(
            f"{per_traj:.0f} bytes per trajectory (sum of the BatchResult arrays' "
            f"nbytes / N; per field: {', '.join(parts)}). Transient memory inside the "
            "core is not included."
        )
        targets.append(
            (
                "summary-only output <= 200 bytes per trajectory",
                per_traj <= 200,
                f"{per_traj:.0f} B",
            )
        )

        # Speed targets against the peers.
        by = {(m.name, m.threads): m for m in methods}
        for fam in ("rk4", "dopri5"):
            peer = by.get((f"numba {fam}", str(threads)))
            if peer is None or ("ii", fam) not in ii_rate or not peer.passed:
                continue
            ratio = ii_rate[("ii", fam)] / peer.rate
            targets.append(
                (f"batch_sim >= 2x numba-parallel ({fam})", ratio >= 2.0, f"{ratio:.2f}x")
            )
            no_worse = ii_err[("ii", fam)] <= ACCURACY_SLACK * peer.max_err
            targets.append(
                (
                    f"accuracy no worse than numba ({fam})",
                    no_worse,
                    f"{ii_err[('ii', fam)]:.2e} vs {peer.max_err:.2e}",
                )
            )
        sp = by.get(("scipy solve_ivp RK45 loop", "1"))
        if sp is not None and sp.passed and ("ii", "dopri5") in ii_rate:
            ratio = ii_rate[("ii", "dopri5")] / sp.rate
            targets.append(
                ("batch_sim dopri5 >= 100x the scipy RK45 loop", ratio >= 100.0, f"{ratio:.0f}x")
            )
        extra.append("\n### Targets\n")
        extra.append("| target | met | measured |")
        extra.append("|---|---|---|")
        for name, ok, val in targets:
            extra.append(f"| {name} | {'yes' if ok else 'NO'} | {val} |")
    extra_text = "\n".join(extra)
    log(extra_text)

    failed = [m for m in timed if not m.passed]
    for m in failed:
        log(
            f"CHECK FAILED: {m.name} threads={m.threads}: {m.status_agree}/{ref_n} statuses "
            f"agree, max error {m.max_err:.2e} (gate {m.gate:g})"
        )

    if not args.no_write:
        load = f"{load_start} at the start, {_loadavg()} at the end"
        args.output.write_text(
            _report(
                args,
                command,
                started,
                threads,
                ref_n,
                refs,
                methods,
                skipped,
                table,
                extra_text,
                load,
            )
        )
        log(f"\nwrote {args.output}")
    return 1 if failed else 0


def _bs_section(bs_methods: list, threads: int, ref_n: int) -> list:
    """Lines of the backstepping summary: batch_sim against the numba peer, same run."""
    if not bs_methods:
        return []
    by = {m.name: m for m in bs_methods}
    core, peer = by.get("ii_manip dopri5, bs"), by.get("numba dopri5, bs")
    out = [
        '\n### Backstepping ("bs"): ii_manip against the numba peer (same workload, same run)\n',
        f"Dormand-Prince 5(4), rtol {wl.RTOL:g}, atol {wl.ATOL:g}, {threads} threads; errors "
        f"against scipy DOP853 on the {ref_n} reference rows of the bs loop "
        f"(gate {ACCURACY_GATE_BS['dopri5']:g}).\n",
        "| method | trajectories/s (median) | steps/traj | RHS evals/traj "
        "| max abs error of final state |",
        "|---|---|---|---|---|",
    ]
    for m in (core, peer):
        if m is None:
            continue
        rate = _fmt_rate(m.rate) if m.passed else "FAILED CHECK"
        out.append(
            f"| {m.name} | {rate} | {m.result.n_steps.mean():,.1f} "
            f"| {m.result.n_rhs.mean():,.0f} | {m.max_err:.2e} |"
        )
    if core is not None and peer is not None:
        ratio = f"{core.rate / peer.rate:.2f}x" if core.passed and peer.passed else "n/a"
        diff = np.abs(core.result.n_steps - peer.result.n_steps)
        out.append(
            f"\nbatch_sim / numba: {ratio}. Accepted steps differ on {int((diff > 0).sum())} of "
            f"{diff.size} rows (largest difference {int(diff.max())}, mean difference "
            f"{float(np.mean(core.result.n_steps - peer.result.n_steps)):+.3f}): the step "
            "control is the same, the rounding of the law is not (see benches/README.md)."
        )
    return out


def _loadavg() -> str:
    try:
        return " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "unknown"


def _git_revision() -> str:
    """Commit of the checkout the benchmark ran from, flagged if the core had local edits."""
    root = Path(__file__).resolve().parents[1]
    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "crates", "python"],
            cwd=root,
            capture_output=True,
            text=True,
        ).stdout.strip()
    except OSError:
        return "unknown"
    if not rev:
        return "unknown"
    return rev + (" with uncommitted changes in crates/ or python/" if dirty else "")


def _versions() -> str:
    out = [f"Python {platform.python_version()}", f"numpy {np.__version__}"]
    for mod in ("scipy", "numba", "jax", "diffrax", "ii_manip"):
        m = sys.modules.get(mod)
        if m is not None:
            out.append(f"{mod} {getattr(m, '__version__', '?')}")
    return ", ".join(out)


def _report(
    args, command, started, threads, ref_n, refs, methods, skipped, table, extra, load
) -> str:
    ref = refs["ii"]
    notes = [
        f'- Workload: the benchmark workload of `benches/workload.py`, N = {args.n}: the "ii" '
        "closed loop with the paper's plant constants, theta ~ U[0, 0.5]^3, "
        "x0 = (U[-0.5, 0.5], U[-0.5, 0.5], 0), theta_hat(0) = (0, 0, theta3), one row of five "
        "uniforms per trajectory from `numpy.random.default_rng(12345)`, t in [0, 20], "
        "divergence above 1e4. RK4: dt = 1e-3. Dormand-Prince 5(4): rtol 1e-6, atol 1e-9. "
        "Summary outputs only (no trajectory storage).",
        f"- Accuracy reference: scipy DOP853 at rtol 1e-10, atol 1e-12 on a random subset of "
        f"{ref_n} trajectories (rows drawn with `default_rng({REF_SUBSET_SEED})`), statuses "
        f"{dict(zip([s.name for s in wl.Status], np.bincount(ref.status, minlength=6).tolist()))}. "
        "Every method is checked on the same rows: all statuses must agree and the largest "
        f"absolute final-state error must stay below {ACCURACY_GATE['rk4']:g} (RK4) or "
        f"{ACCURACY_GATE['dopri5']:g} (Dormand-Prince); otherwise its speed is not reported.",
        "- Speed: wall time of one call for the whole batch (inputs already in memory). "
        f"{args.repeats} rounds run round-robin over the methods; in each round a method is "
        f"called back to back until {args.min_time:g} s have passed (at least once), and every "
        "call is a sample. Median and min-max over all samples of trajectories per second. "
        '"ii_manip speed-up" = ii_manip\'s median rate with the same '
        'integrator divided by the row\'s. "CPU us/traj" is the process CPU time (user + '
        "system, all threads) of a timed call divided by its trajectories, median over calls: "
        "less sensitive than wall time to other work on a shared machine; above the wall time "
        "per trajectory times the threads when threads spin while waiting.",
        "- The scipy loop is timed on the reference subset only and its rate scaled "
        "(rows / seconds): at ~65 trajectories/s the full batch would take minutes.",
        "- numba: compiled before timing (cached on disk). JAX: compiled ahead of time for this "
        "batch size before timing; under `vmap` the batched loop runs until the slowest "
        "trajectory finishes, its RHS count is 6 x attempted steps + 1 (verified with a "
        "counting callback in the tests).",
        "- The numpy peer is single-threaded by construction (elementwise ufuncs, no BLAS).",
    ]
    if any(m.controller == "bs" for m in methods):
        bs_ref = refs["bs"]
        counts = np.bincount(bs_ref.status, minlength=6).tolist()
        st = dict(zip([s.name for s in wl.Status], counts))
        notes.append(
            '- Rows marked ", bs": the same workload rows and Dormand-Prince settings with the '
            'adaptive-backstepping loop ("bs", default gains c = (1, 1, 1), gamma = (1, 1, 1), '
            "theta3_min = 0, projection of th3_hat). The numba peer runs the SymPy-derived, "
            "unexpanded, CSE'd law of `benches/bs_law.py` with the integrator of the I&I numba "
            "peer. "
            "They are checked against scipy DOP853 at rtol 1e-10 of the bs loop on the same "
            f"rows (statuses {st}), with the gate {ACCURACY_GATE_BS['dopri5']:g} (see "
            "`ACCURACY_GATE_BS` in `run.py`), and their speed-up is against ii_manip's bs row."
        )
        for m in methods:
            if m.name == "numba dopri5, bs" and m.times:
                calls = f"{len(m.times)} call" + ("s" if len(m.times) != 1 else "")
                notes[-1] += (
                    f" One call of the numba bs peer takes {statistics.median(m.times):.1f} s "
                    f"(median of {calls})."
                )
    for s in skipped:
        notes.append(f"- Skipped {s}.")
    notes_text = "\n".join(notes)
    cores = os.cpu_count()
    return f"""# Benchmark results

Produced by `benches/run.py`; see `benches/README.md` for what each method is.

- Command: `{command}`
- Date: {started.strftime("%Y-%m-%d %H:%M UTC")}
- Machine: {_cpu_model()}, {cores} logical CPUs, {platform.system()} {platform.release()}
- Software: {_versions()}
- Source: commit {_git_revision()}
- Threads for the parallel methods: {threads}
- Load average (1 / 5 / 15 min): {load}

The machine may be shared: other work on its cores slows every method and hides thread scaling,
so compare the rows of one run with each other rather than figures across runs.

## Throughput and accuracy

{table}

{notes_text}
{extra}
"""


if __name__ == "__main__":
    sys.exit(main())

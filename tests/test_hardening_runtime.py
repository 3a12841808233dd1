"""Runtime hardening: panics, Ctrl-C, the GIL, concurrent callers and memory limits.

- A panic inside a Rust worker thread is a RuntimeError (not pyo3's PanicException, a
  BaseException), the interpreter survives it and the next batch works; in a subprocess too,
  so that an abort would show as a signal exit.
- SIGINT during a ``batch_sim`` of hours (in a subprocess), of one row or many, raises
  KeyboardInterrupt, stops the workers, and leaves the interpreter usable. How soon is the
  core's promise, tested there without a clock: a row looks for a signal every
  ``POLL_EVERY`` steps (crates/ii_core/tests/batch.rs) and a cancelled batch stops its workers
  after their current step.
- Worker threads stay bounded: one pool serves every thread count.
- ``batch_sim`` releases the GIL: a Python thread keeps counting while it runs, and two Python
  threads calling it at once get results bit-identical to serial calls.
- Outputs that cannot fit in memory are refused at once with a ValueError giving the size; a
  summary-only batch of 10^6 trajectories works.

No test here times the code: each checks what happened (a line the child printed, an order of
events, a size). The subprocess tests give up on their child after a minute, a bound against
hanging, not a measure.
"""

from __future__ import annotations

import dataclasses
import os
import queue
import re
import resource
import signal
import subprocess
import sys
import textwrap
import threading
import time

import ii_manip as im
import numpy as np
import pytest

THETA = np.array([0.1, 0.2, 0.3])
X0 = np.array([0.5, 0.0, 0.0])
TH_A = np.array([0.0, 0.0, 0.3])
CHILD_ENV = {**os.environ, "RUST_BACKTRACE": "0", "PYTHONUNBUFFERED": "1"}
#: How long a child may take to answer before the test gives up on it (not a measure).
PATIENCE = 60.0


def assert_identical(a: im.BatchResult, b: im.BatchResult) -> None:
    for f in dataclasses.fields(a):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if va is None or vb is None:
            assert va is None and vb is None, f.name
        else:
            assert va.dtype == vb.dtype and va.shape == vb.shape, f.name
            assert np.array_equal(va, vb, equal_nan=True), f.name


def small_batch(n: int = 8, **kw) -> im.BatchResult:
    rng = np.random.default_rng(n)
    theta = rng.uniform(0.0, 0.3, (n, 3))
    x0 = np.c_[rng.uniform(-1.0, 1.0, (n, 2)), np.zeros(n)]
    th0 = np.c_[np.zeros((n, 2)), theta[:, 2]]
    return im.batch_sim(theta, x0, th0, **{"t_final": 2.0, **kw})


class Child:
    """A Python child process whose stdout lines can be awaited with a deadline."""

    def __init__(self, code: str) -> None:
        self.proc = subprocess.Popen(
            [sys.executable, "-c", textwrap.dedent(code)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=CHILD_ENV,
        )
        self.lines: queue.Queue[tuple[float, str | None]] = queue.Queue()
        threading.Thread(target=self._read, daemon=True).start()

    def _read(self) -> None:
        assert self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.put((time.monotonic(), line.strip()))
        self.lines.put((time.monotonic(), None))

    def expect(self, prefix: str, timeout: float) -> tuple[float, str]:
        """The time and text of the next line, which must start with ``prefix``."""
        try:
            when, line = self.lines.get(timeout=timeout)
        except queue.Empty:
            raise AssertionError(f"no {prefix!r} line within {timeout} s") from None
        if line is None:
            raise AssertionError(f"child ended before {prefix!r}: {self.stderr()}")
        assert line.startswith(prefix), (line, self.stderr())
        return when, line

    def stderr(self) -> str:
        if self.proc.poll() is None:
            return "(still running)"
        assert self.proc.stderr is not None
        return self.proc.stderr.read()[-3000:]

    def kill(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)


# --------------------------------------------------------------------------------------------
# Panics


def test_worker_panic_is_a_runtime_error_and_the_next_batch_works():
    expected = small_batch(num_threads=1)
    for _ in range(5):
        with pytest.raises(RuntimeError, match="panic") as info:
            im._ii_core._panic_in_worker()
        # A RuntimeError is an Exception: `except Exception` in user code catches it.
        assert isinstance(info.value, Exception)
        assert type(info.value).__name__ != "PanicException"
    # The panicking pool is the one a default multi-row batch uses (two threads); it still
    # works, and gives what a single thread gives.
    assert_identical(small_batch(num_threads=2), expected)
    assert_identical(small_batch(), expected)


PANIC_CHILD = """
import ii_manip as im, numpy as np
try:
    im._ii_core._panic_in_worker()
except RuntimeError as exc:
    print("caught", type(exc).__name__, flush=True)
r = im.batch_sim(np.tile([0.1, 0.2, 0.3], (4, 1)), [0.5, 0.0, 0.0], [0.0, 0.0, 0.3], t_final=1.0)
print("after", r.status.tolist(), flush=True)
im._ii_core._panic_in_worker()  # uncaught: an ordinary traceback, exit status 1
"""


def test_worker_panic_in_a_subprocess_neither_aborts_nor_kills_the_interpreter():
    proc = subprocess.run(
        [sys.executable, "-c", PANIC_CHILD],
        capture_output=True,
        text=True,
        timeout=60,
        env=CHILD_ENV,
    )
    assert proc.stdout.splitlines() == ["caught RuntimeError", "after [0, 0, 0, 0]"], (
        proc.stdout + proc.stderr
    )
    # An abort (panic = "abort", or a panic across the FFI boundary) would be -SIGABRT.
    assert proc.returncode == 1, (proc.returncode, proc.stderr[-2000:])
    assert "RuntimeError: internal error in ii_manip's core" in proc.stderr
    assert "PanicException" not in proc.stderr


# --------------------------------------------------------------------------------------------
# Ctrl-C

SIGINT_CHILD = """
import signal, sys, time
import numpy as np
import ii_manip as im

n = {rows}
theta = np.tile([0.1, 0.2, 0.3], (n, 1))
x0 = np.tile([0.5, 0.0, 0.0], (n, 1))
th0 = np.tile([0.0, 0.0, 0.3], (n, 1))
# A process started in the background by a shell without job control inherits SIGINT as
# ignored, and Python then keeps it ignored; a user's interactive Python has this handler.
signal.signal(signal.SIGINT, signal.default_int_handler)
print("started", flush=True)
try:
    # Meant to run for hours: beyond RK4's default budget, so the budget is given.
    im.batch_sim(theta, x0, th0, method="rk4", dt={dt}, t_final={t_final}, max_steps=10**12)
except KeyboardInterrupt:
    print("interrupted", flush=True)
    # The workers must have stopped: no CPU is burnt while this thread sleeps.
    c0 = time.process_time()
    time.sleep(0.5)
    busy = time.process_time() - c0
    r = im.batch_sim(np.tile(theta[0], (4, 1)), x0[0], th0[0], t_final=1.0)
    print("after", busy, r.status.tolist(), flush=True)
    sys.exit(0)
print("finished", flush=True)
sys.exit(1)
"""


def interrupt_child(rows: int, dt: float, t_final: float) -> None:
    """Start the child, SIGINT it once it is inside the batch, and check that the batch
    ended in a KeyboardInterrupt (it would otherwise run for hours) with its workers
    stopped and the interpreter usable."""
    child = Child(SIGINT_CHILD.format(rows=rows, dt=dt, t_final=t_final))
    try:
        child.expect("started", timeout=PATIENCE)
        time.sleep(0.5)  # let the child enter the batch; any moment inside it will do
        assert child.proc.poll() is None, child.stderr()
        child.proc.send_signal(signal.SIGINT)
        child.expect("interrupted", timeout=PATIENCE)
        _, after = child.expect("after", timeout=PATIENCE)
        busy = float(after.split()[1])
        assert after.endswith("[0, 0, 0, 0]"), after
        # CPU time of the child while its main thread slept: workers still running would
        # spend about a second of it per worker.
        assert busy < 0.25, f"{busy:.2f} s of CPU while sleeping: workers still running"
        assert child.proc.wait(timeout=PATIENCE) == 0, child.stderr()
    finally:
        child.kill()


def test_sigint_interrupts_a_long_batch():
    # 200 rows of 5 * 10^8 RK4 steps: hours of work on two cores.
    interrupt_child(rows=200, dt=1e-5, t_final=5000.0)


def test_sigint_interrupts_a_long_single_row_batch():
    # A one-row batch (so every simulate()) runs on the calling thread, which looks for
    # signals from inside the integration loop. One row of 5 * 10^10 RK4 steps: hours.
    interrupt_child(rows=1, dt=1e-6, t_final=50000.0)


# --------------------------------------------------------------------------------------------
# The GIL


class Worker:
    """A Python thread that, once told the batch has started, does a fixed amount of pure
    Python work (it needs the GIL throughout) and records whether the batch was still running
    when it finished."""

    #: Loop iterations: tens of milliseconds of Python, many of the interpreter's switch
    #: intervals (5 ms), and a small share of the batch below.
    WORK = 2_000_000

    def __init__(self) -> None:
        self.started = threading.Event()
        self.batch_done = False
        self.finished_during_batch: bool | None = None
        self._thread = threading.Thread(target=self._work, daemon=True)

    def _work(self) -> None:
        self.started.wait()
        total = 0
        for i in range(self.WORK):
            total += i
        assert total == self.WORK * (self.WORK - 1) // 2
        self.finished_during_batch = not self.batch_done

    def __enter__(self) -> Worker:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.started.set()
        self._thread.join(timeout=PATIENCE)


@pytest.mark.parametrize("rows", [1, 4], ids=["inline-one-row", "worker-threads"])
def test_the_gil_is_released_while_batch_sim_runs(rows):
    theta = np.tile(THETA, (rows, 1))
    # RK4 on one worker thread (the other core is left to the Python thread): 1.5 * 10^7
    # steps in all, far more work than the thread's loop. Held GIL, the thread could run only
    # between `started` and the call (one switch interval at most, too little for its loop)
    # and after the call: it would finish after the batch.
    kw = dict(method="rk4", dt=1e-5, t_final=150.0 / rows, num_threads=1, max_steps=10**12)
    with Worker() as worker:
        worker.started.set()
        res = im.batch_sim(theta, X0, TH_A, **kw)
        worker.batch_done = True
    assert np.all(res.status == im.Status.OK)
    assert worker.finished_during_batch is True, "the Python thread could not run during the batch"


def test_two_threads_calling_batch_sim_at_once_match_serial_calls():
    rng = np.random.default_rng(7)
    n = 512
    jobs = []
    for controller, threads in (("bs", 1), ("ii", 2)):
        theta = rng.uniform(0.0, 0.3, (n, 3))
        x0 = np.c_[rng.uniform(-1.0, 1.0, (n, 2)), np.zeros(n)]
        kw = dict(
            controller=controller,
            rtol=1e-10,
            atol=1e-12,
            t_final=20.0,
            t_eval=np.linspace(0.0, 20.0, 101),
            num_threads=threads,
        )
        jobs.append((theta, x0, np.c_[np.zeros((n, 2)), theta[:, 2]], kw))
    serial = [im.batch_sim(*args, **kw) for *args, kw in jobs]
    # Thread 0 makes one long 'bs' call; thread 1 makes short 'ii' calls until one of them
    # began and ended while thread 0's call was in progress (both ends seen inside it).
    barrier = threading.Barrier(2)
    long_running = threading.Event()
    long_done = threading.Event()
    results: list = [None, []]
    inside: list[bool] = []

    def long_call() -> None:
        *args, kw = jobs[0]
        barrier.wait()
        long_running.set()
        results[0] = im.batch_sim(*args, **kw)
        long_done.set()

    def short_calls() -> None:
        *args, kw = jobs[1]
        barrier.wait()
        long_running.wait()
        while not long_done.is_set() and len(results[1]) < 50:
            results[1].append(im.batch_sim(*args, **kw))
            inside.append(not long_done.is_set())
        results[1].append(im.batch_sim(*args, **kw))

    threads = [threading.Thread(target=f) for f in (long_call, short_calls)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=10 * PATIENCE)
    assert results[0] is not None, "thread 0 failed"
    assert_identical(results[0], serial[0])
    assert len(results[1]) >= 2, "thread 1 failed"
    for r in results[1]:
        assert_identical(r, serial[1])
    # A short call after the first (so begun once the long one was surely under way) that
    # ended before the long one had: the two calls were in progress at the same time.
    assert any(inside[1:]), "no call of thread 1 ran while thread 0's call was in progress"


# --------------------------------------------------------------------------------------------
# Memory


def _peak_rss() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024  # kB on Linux


def test_outputs_beyond_memory_are_refused_at_once_with_their_size():
    n, n_t = 10**6, 10**5
    row = np.broadcast_to(THETA, (n, 3))  # views: no N x 3 inputs allocated by the test
    t_eval = np.linspace(0.0, 1.0, n_t)
    need_gib = n * (n_t * 7 + 15) * 8 / 2**30  # states (6) + u per sample, row summaries
    before = _peak_rss()
    with pytest.raises(ValueError) as info:
        im.batch_sim(row, np.broadcast_to(X0, (n, 3)), TH_A, t_final=1.0, t_eval=t_eval)
    msg = str(info.value)
    assert msg.startswith("t_eval:"), msg
    sizes = [float(x) for x in re.findall(r"([0-9.]+) GiB", msg)]
    assert len(sizes) == 2, msg
    assert sizes[0] == pytest.approx(need_gib, rel=1e-3), msg
    assert sizes[1] < sizes[0], msg
    # Refused before any work: nothing like the outputs was allocated (the inputs made
    # contiguous are 72 MB).
    assert _peak_rss() - before < 512 * 2**20


def test_summary_only_batch_of_a_million_trajectories():
    n = 10**6
    rng = np.random.default_rng(3)
    theta = rng.uniform(0.0, 0.3, (n, 3))
    x0 = np.c_[rng.uniform(-0.5, 0.5, (n, 2)), np.zeros(n)]
    th0 = np.c_[np.zeros((n, 2)), theta[:, 2]]
    kw = dict(method="rk4", dt=0.01, t_final=0.05)
    res = im.batch_sim(theta, x0, th0, **kw)
    assert len(res) == n
    assert res.status.shape == (n,) and res.status.dtype == np.int8
    assert np.all(res.status == im.Status.OK)
    assert res.state_final.shape == (n, 6) and np.all(np.isfinite(res.state_final))
    for name in ("t_reached", "n_steps", "n_rejected", "n_rhs", *im.METRICS):
        assert getattr(res, name).shape == (n,), name
    assert res.t is None and res.states is None and res.u is None
    assert np.all(res.t_reached == 0.05) and np.all(res.n_steps == 5)
    # Rows are independent of the batch they are in.
    pick = rng.choice(n, 5, replace=False)
    few = im.batch_sim(theta[pick], x0[pick], th0[pick], **kw)
    for f in ("status", "t_reached", "state_final", "n_steps", *im.METRICS):
        assert np.array_equal(getattr(res, f)[pick], getattr(few, f), equal_nan=True), f


# The main thread, a few others, and at most the largest pool.
THREAD_LIMIT = 16 + 8
THREADS_CHILD = f"""
import os
import time
LIMIT = {THREAD_LIMIT}
import numpy as np
import ii_manip as im
theta = np.tile([0.1, 0.2, 0.3], (64, 1))  # enough rows for several chunks
for k in range(1, 17):
    for controller in ("ii", "bs"):
        im.batch_sim(theta, [0.5, 0.0, 0.0], controller=controller, t_final=0.1, num_threads=k)
# A replaced pool's threads end on their own after its last call returns, not at once: give
# them a few seconds on a busy machine, so that only threads that stay are counted.
deadline = time.monotonic() + 10.0
while len(os.listdir("/proc/self/task")) > LIMIT and time.monotonic() < deadline:
    time.sleep(0.05)
print(len(os.listdir("/proc/self/task")))
"""


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="needs /proc")
def test_worker_threads_stay_bounded_across_thread_counts():
    proc = subprocess.run(
        [sys.executable, "-c", THREADS_CHILD], capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert int(proc.stdout) <= THREAD_LIMIT, (proc.stdout, proc.stderr[-2000:])

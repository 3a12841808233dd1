"""Running picklable tasks on an executor while the driver stays responsive to Ctrl-C.

The driver thread never blocks inside a long native call: tasks run on the executor (by default
one daemon thread, since each ``batch_sim`` call already uses every core), and the driver waits
on their futures in short slices. A KeyboardInterrupt therefore lands within a fraction of a
second; pending tasks are cancelled, results that have already arrived are still handed to
``on_result`` (so they reach the disk), and the interrupt is re-raised. A task still running on
the daemon thread is abandoned: its result is never written, and the thread dies with the
process.
"""

from __future__ import annotations

import concurrent.futures as cf
import queue
import threading
from collections.abc import Iterable, Sequence
from typing import Any, Callable

from .progress import ProgressBar

__all__ = ["DaemonThreadExecutor", "run_tasks"]

_POLL = 0.1  # seconds between checks for Ctrl-C and progress redraws


class DaemonThreadExecutor(cf.Executor):
    """An executor running tasks one after another on a single daemon thread.

    Unlike :class:`concurrent.futures.ThreadPoolExecutor`, whose threads the interpreter joins
    at exit, a daemon thread busy in a long native call does not keep an interrupted process
    alive.
    """

    def __init__(self, name: str = "ii_manip-sweep") -> None:
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._shutdown = False
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._work, name=name, daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            future, fn, args, kwargs = item
            if not future.set_running_or_notify_cancel():
                continue
            try:
                result = fn(*args, **kwargs)
            except BaseException as exc:  # noqa: BLE001 - handed to the future's owner
                future.set_exception(exc)
            else:
                future.set_result(result)

    def submit(self, fn: Callable[..., Any], /, *args: Any, **kwargs: Any) -> cf.Future:
        with self._lock:
            if self._shutdown:
                raise RuntimeError("cannot submit after shutdown")
            future: cf.Future = cf.Future()
            self._queue.put((future, fn, args, kwargs))
            return future

    def shutdown(self, wait: bool = True, *, cancel_futures: bool = False) -> None:
        with self._lock:
            self._shutdown = True
        if cancel_futures:
            while True:
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item is not None:
                    item[0].cancel()
        self._queue.put(None)
        if wait:
            self._thread.join()


def _default_window(executor: cf.Executor, own: bool) -> int | None:
    if own:
        return 2  # one task running, the next one queued while the driver writes results
    workers = getattr(executor, "_max_workers", None)
    if isinstance(workers, int) and workers > 0:
        return 2 * workers
    return None  # e.g. a Dask executor: let its scheduler see every task


def run_tasks(
    fn: Callable[[Any], Any],
    tasks: Sequence[Any] | Iterable[Any],
    on_result: Callable[[Any, Any], None],
    *,
    executor: cf.Executor | None = None,
    weight: Callable[[Any], int] = lambda task: 1,
    progress: ProgressBar | None = None,
    max_in_flight: int | None = None,
) -> None:
    """Run ``fn(task)`` for every task and call ``on_result(task, result)`` in the driver.

    Parameters
    ----------
    fn : picklable top-level function (it may run in another process or machine)
    tasks : picklable task descriptions
    on_result : called in the calling thread, in completion order
    executor : any :class:`concurrent.futures.Executor`; None runs the tasks on a private
        daemon thread
    weight : units of progress per task
    progress : progress bar to update
    max_in_flight : at most this many submitted, unfinished tasks (None: a default suited to
        the executor)

    Raises
    ------
    KeyboardInterrupt
        Re-raised after pending tasks are cancelled and finished results were handed over.
    Exception
        The first exception raised by a task, after the others are cancelled.
    """
    own = executor is None
    ex: cf.Executor = DaemonThreadExecutor() if own else executor  # type: ignore[assignment]
    window = max_in_flight if max_in_flight is not None else _default_window(ex, own)
    todo = iter(tasks)
    in_flight: dict[cf.Future, Any] = {}
    exhausted = False

    def fill() -> None:
        nonlocal exhausted
        while not exhausted and (window is None or len(in_flight) < window):
            try:
                task = next(todo)
            except StopIteration:
                exhausted = True
                return
            in_flight[ex.submit(fn, task)] = task

    def harvest(futures: Iterable[cf.Future]) -> None:
        for fut in futures:
            task = in_flight.pop(fut)
            result = fut.result()  # re-raises a task's exception here
            on_result(task, result)
            if progress is not None:
                progress.update(weight(task))

    try:
        fill()
        while in_flight:
            done, _ = cf.wait(list(in_flight), timeout=_POLL, return_when=cf.FIRST_COMPLETED)
            if done:
                harvest(done)
                fill()
            elif progress is not None:
                progress.refresh()
    except KeyboardInterrupt:
        for fut in list(in_flight):
            fut.cancel()
        # Keep what already came back; a second Ctrl-C here skips it.
        finished = [f for f in in_flight if f.done() and not f.cancelled() and not f.exception()]
        harvest(finished)
        raise
    except BaseException:
        for fut in list(in_flight):
            fut.cancel()
        raise
    finally:
        if own:
            ex.shutdown(wait=False, cancel_futures=True)

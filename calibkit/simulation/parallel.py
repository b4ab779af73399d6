"""Independent tasks over one shared context, in this process or spread over processes, with
the same results either way.

``run_tasks(context, tasks, jobs)`` runs ``task(context)`` for every task. With ``jobs`` > 1
the calling process and ``jobs - 1`` worker processes share the work: the workers get the
context once (when they start) and take tasks from the end of the list, a shrinking share
at a time (a share of what is left: few crossings between processes, small last shares),
while this process takes them one by one from the front, so the tasks start at once, before
the workers have finished importing (no chunk leaves before a worker has started). Tasks
whose modules this process has not imported can go to ``jobs`` workers alone (``here``
False) while it waits. Workers come from the ``forkserver`` start method
where the platform has it (the server imports the task modules once; every later pool forks
from it), else ``spawn``: both are safe with Pinocchio and with BLAS thread pools, unlike a
plain ``fork``. Every process runs its BLAS with one thread (threadpoolctl), so ``jobs``
processes do not oversubscribe the cores and each task computes exactly the same bits
wherever it runs. As with any use of multiprocessing, a script that calls this with
``jobs`` > 1 does its work under ``if __name__ == "__main__":`` (the workers re-run the
main script's top level).
"""

from __future__ import annotations

import contextlib
import multiprocessing
import multiprocessing.forkserver
import numbers
import os
import pickle
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass
from queue import SimpleQueue
from typing import Any

from threadpoolctl import threadpool_limits

from calibkit.errors import CalibkitError, InputError, InvalidOption, NumericalError

Task = Callable[[Any], Any]


@dataclass(frozen=True)
class TaskOutcome:
    """What a task returned, how long it ran (s) and in which process."""

    value: Any
    seconds: float
    process_id: int

_WORKER_CONTEXT: Any = None
# the share of the queue a worker takes at a time: 1 / (CHUNKS_PER_PROCESS x processes), so
# that few tasks cross between processes one by one (each crossing costs this process thread
# switches) and the last chunks are small
CHUNKS_PER_PROCESS = 4
# how often this process looks for the workers' outcomes once it has no task of its own (s)
COLLECT_POLL_S = 0.01


# the most processes ``jobs`` asks for (the command line's --jobs range; the API took 10**9)
MAX_JOBS = 1024


def checked_jobs(jobs: object) -> int:
    """``jobs`` as a plain int from 0 (one process per core) to MAX_JOBS: an integer, a
    numpy one too (api.md: numpy scalars are numbers), not a bool or a float."""
    if isinstance(jobs, bool) or not isinstance(jobs, numbers.Integral) \
            or not 0 <= int(jobs) <= MAX_JOBS:
        raise InvalidOption("jobs", jobs, f"an integer from 0 to {MAX_JOBS} (0: one per "
                            "core)")
    return int(jobs)


def resolve_jobs(jobs: int) -> int:
    """``jobs`` processes, 0 meaning one per core available to this process."""
    jobs = checked_jobs(jobs)
    if jobs == 0:
        affinity = getattr(os, "sched_getaffinity", None)
        return len(affinity(0)) if affinity is not None else (os.cpu_count() or 1)
    return jobs


def _start_method() -> str:
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


def task_modules(tasks: Sequence[Task]) -> list[str]:
    """The modules that define ``tasks`` (what a worker must import to run them)."""
    modules = {getattr(t, "__module__", None) or type(t).__module__ for t in tasks}
    return sorted(modules - {"builtins", "__main__"})


def _init_worker(context: Any) -> None:
    global _WORKER_CONTEXT
    threadpool_limits(limits=1)
    _WORKER_CONTEXT = context


def _timed(task: Task, context: Any) -> TaskOutcome:
    started = time.perf_counter()
    value = task(context)
    return TaskOutcome(value, time.perf_counter() - started, os.getpid())


def _portable(error: CalibkitError) -> CalibkitError:
    """``error`` if it survives pickling (the way back from a worker), else the nearest of
    InputError / NumericalError with the same message."""
    try:
        pickle.loads(pickle.dumps(error))
        return error
    except Exception:  # noqa: BLE001 - any failure to rebuild the error
        kind = InputError if isinstance(error, InputError) else NumericalError
        return kind(str(error))


def _started() -> None:
    """Nothing: done once a worker has started."""


def _run_in_worker(chunk: tuple[Task, ...]) -> list[TaskOutcome]:
    try:
        return [_timed(task, _WORKER_CONTEXT) for task in chunk]
    except CalibkitError as error:
        raise _portable(error) from None


def run_tasks(context: Any, tasks: Sequence[Task], jobs: int = 1,
              on_done: Callable[[int], None] | None = None,
              here: bool = True) -> list[TaskOutcome]:
    """The outcome of each task, in the order of ``tasks``; ``on_done(k)`` is called in this
    process as task k finishes. ``context`` and the tasks must pickle when ``jobs`` > 1. An
    error of any task is raised here (the remaining tasks are dropped). Without ``here``,
    this process runs none of them when ``jobs`` > 1 (``jobs`` workers do, while it waits:
    for tasks whose modules it has not imported and the workers' server has)."""
    jobs = resolve_jobs(jobs)
    results: list[TaskOutcome | None] = [None] * len(tasks)

    def finished(k: int, outcome: TaskOutcome) -> None:
        results[k] = outcome
        if on_done is not None:
            on_done(k)

    queue = deque(range(len(tasks)))
    workers = min(jobs, len(tasks)) - (1 if here or jobs == 1 else 0)
    with threadpool_limits(limits=1):
        if workers < 1:
            while queue:
                k = queue.popleft()
                finished(k, _timed(tasks[k], context))
        else:
            _share(context, tasks, workers, queue, finished, here)
    done = [r for r in results if r is not None]
    if len(done) != len(tasks):
        raise NumericalError(f"only {len(done)} of {len(tasks)} tasks came back from the "
                             "worker processes; run with `jobs` = 1")
    return done


def start_worker_server(modules: Sequence[str] = ()) -> multiprocessing.context.BaseContext:
    """The start method's context, its fork server (if it uses one) started now without
    waiting for it, to import this module and ``modules`` once for all its workers: calling
    this early lets the server import while this process still prepares the tasks. Only
    those modules: the server starts sooner, and a worker that re-runs the main script, as
    multiprocessing does, imports the rest itself. Safe to call again (a running server
    keeps its modules)."""
    global _SERVER_STARTED_BY
    context_type = multiprocessing.get_context(_start_method())
    if context_type.get_start_method() == "forkserver":
        context_type.set_forkserver_preload(sorted({__name__, *modules}))
        if _SERVER_STARTED_BY == os.getpid():
            # running already: no window in which a Ctrl-C or hang-up would be ignored
            # (a signal that arrives while its disposition is SIG_IGN is discarded)
            multiprocessing.forkserver.ensure_running()
        else:
            with _server_ignoring_group_signals():
                multiprocessing.forkserver.ensure_running()
            _SERVER_STARTED_BY = os.getpid()
    return context_type


# the process that started the fork server (a forked child has its own, or none)
_SERVER_STARTED_BY: int | None = None


# the signals a terminal sends to its whole process group (Ctrl-C, a hang-up): the fork
# server, its workers and multiprocessing's resource tracker ignore them, and this process
# alone reports them and ends the workers
GROUP_SIGNALS = (signal.SIGINT, signal.SIGHUP)


@contextlib.contextmanager
def _server_ignoring_group_signals():
    """GROUP_SIGNALS ignored by the fork server this starts (and the resource tracker it
    starts first): they, and every worker forked from the server, inherit the ignored
    signals, so a Ctrl-C or a hang-up of the terminal (sent to the whole process group) is
    handled by this process alone, which reports it in one line and ends the workers.
    Without this, a Ctrl-C while the server imported its modules printed the server's
    KeyboardInterrupt traceback, and a hang-up killed the resource tracker (its warning and
    KeyError tracebacks). (A blocked signal does not survive the server's exec; an ignored
    one does.) The signals are blocked here meanwhile; one already pending is delivered at
    once and the server starts later; one that arrives during the few milliseconds of the
    spawn itself is lost."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous_mask = signal.pthread_sigmask(signal.SIG_BLOCK, set(GROUP_SIGNALS))
    try:
        if set(GROUP_SIGNALS) & signal.sigpending():
            signal.pthread_sigmask(signal.SIG_SETMASK, previous_mask)  # raises here
        handlers = {signum: signal.signal(signum, signal.SIG_IGN) for signum in GROUP_SIGNALS}
        try:
            yield
        finally:
            for signum, handler in handlers.items():
                signal.signal(signum, handler)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous_mask)


def _take_chunk(queue: deque[int], parts: int) -> list[int]:
    """About ``1/parts`` of ``queue`` (at least one task, none if it is empty), from its end."""
    chunk = []
    for _ in range(max(1, len(queue) // parts)):
        k = _take(queue, from_end=True)
        if k is None:
            break
        chunk.append(k)
    return chunk


def _take(queue: deque[int], from_end: bool) -> int | None:
    """The next task of ``queue`` (both threads take from it; deque ends are atomic)."""
    try:
        return queue.pop() if from_end else queue.popleft()
    except IndexError:
        return None


def _share(context: Any, tasks: Sequence[Task], workers: int, queue: deque[int],
           finished: Callable[[int, TaskOutcome], None], here: bool = True) -> None:
    """This process (if ``here``) and ``workers`` worker processes run the tasks of ``queue``.

    A feeder thread starts the workers (that blocks until a worker has its context, and for a
    fork server until the server has imported its modules), waits until one has started, and
    keeps two chunks per worker in flight, taken from the end of the queue
    (:func:`_take_chunk`); this thread takes tasks from the front, runs them, and collects the
    workers' outcomes between its own."""
    context_type = start_worker_server(task_modules(tasks))
    pool = ProcessPoolExecutor(workers, mp_context=context_type, initializer=_init_worker,
                               initargs=(context,))
    outcomes: SimpleQueue[tuple[list[int], Future]] = SimpleQueue()
    stop = threading.Event()

    failures: list[BaseException] = []

    def feed() -> None:
        in_flight: dict[Future, list[int]] = {}
        try:
            started = pool.submit(_started)
            # no chunk leaves the queue before a worker has started: a worker still
            # importing would hold tasks this process could have run meanwhile
            while not stop.is_set() and queue and not wait([started], 0.01).done:
                pass
            while not stop.is_set():
                while len(in_flight) < 2 * workers:
                    chunk = _take_chunk(queue, CHUNKS_PER_PROCESS * (workers + 1))
                    if not chunk:
                        break
                    in_flight[pool.submit(_run_in_worker, tuple(tasks[k] for k in chunk))] = \
                        chunk
                if not in_flight:
                    return
                for future in wait(in_flight, return_when=FIRST_COMPLETED).done:
                    outcomes.put((in_flight.pop(future), future))
        except BaseException as error:  # noqa: BLE001 - e.g. a broken pool: raised in collect
            failures.append(error)

    def collect() -> None:
        while not outcomes.empty():
            chunk, future = outcomes.get()
            try:
                chunk_outcomes = future.result()
            except CalibkitError:
                raise
            except Exception as error:  # a worker died (BrokenProcessPool) or could not pickle
                raise NumericalError(f"a worker process failed ({error!r}); run with `jobs` = "
                                     "1") from error
            for k, outcome in zip(chunk, chunk_outcomes):
                finished(k, outcome)
        if failures:
            raise NumericalError(f"a worker process failed ({failures[0]!r}); run with "
                                 "`jobs` = 1") from failures[0]

    feeder = threading.Thread(target=feed, daemon=True)
    all_done = False
    try:
        feeder.start()
        while here and (k := _take(queue, from_end=False)) is not None:
            finished(k, _timed(tasks[k], context))
            collect()
        while feeder.is_alive():  # the workers' outcomes as they come: an error at once
            feeder.join(COLLECT_POLL_S)
            collect()
        collect()
        all_done = True
    finally:
        stop.set()
        feeder.join()
        # every outcome is in: no waiting for a worker still starting up (it ends once it
        # has; the interpreter waits for it at exit); after an error, the chunks not yet
        # started are cancelled and those running finish before it is reported
        pool.shutdown(wait=not all_done, cancel_futures=True)

"""Executors for `higs batch`: local worker processes with hard timeouts, and Dask.

Local: ``jobs`` long-lived worker processes (``forkserver`` context with the heavy modules
preloaded, so a replacement worker starts in milliseconds; ``spawn`` where forkserver is missing).
Each worker takes one plant at a time over a pipe and answers :data:`STARTED` as soon as it has
the plant: the timeout counts from that moment (the plant's own work: loading, hashing and every
step), never the worker's start-up or the wait in the queue. A plant that exceeds it has its
worker's whole process group (the worker and any helper process a step started) killed and
replaced, and becomes an error row ``timed out``; a worker that dies
(crash, OOM kill) or does not take its plant within :data:`START_LIMIT_S` turns its plant into an
error row. The other plants go on.

Dask: one task per plant on an existing scheduler. Dask cannot kill a running task, so the
timeout is enforced inside the task: the steps run in a helper thread and the task returns an
error row when the deadline passes (that thread runs on in the worker until its step returns).
The Dask workers need the same higs installed (tasks call :func:`run_plant` by reference). The
plant file and its FRD data travel with each task, so no shared file system is needed.
"""

from __future__ import annotations

import contextlib
import math
import multiprocessing as mp
import os
import signal
import time
import uuid
from collections import deque
from multiprocessing.connection import wait
from typing import Any, Callable, Iterable, Iterator

from higs_cli.batch.worker import Task, error_record, run_plant

OnResult = Callable[[dict[str, Any]], None]
PRELOAD = ["higs_cli.batch.preload"]
STARTED = "started"     # a worker's answer when it has received its plant (the clock starts)
STAGE = "stage"         # (STAGE, name): the worker starts loading the plant or one of its steps
# a worker that has not taken its plant after this long is stuck (its start-up is done before
# it gets a plant: the forkserver preloads the heavy modules before it forks a worker)
START_LIMIT_S = 120.0


# Workers run single-threaded BLAS/OpenMP (unless the user set these): parallelism comes from
# --jobs, and threaded BLAS on top of it oversubscribes the cores (measured: 44-state certify
# 2.0 s with 1 thread vs 5.8 s with 2 on a loaded 2-core machine).
THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


@contextlib.contextmanager
def _single_threaded_children() -> Iterator[None]:
    """Processes started inside (and the forkserver, if started here) inherit 1-thread BLAS."""
    added = [v for v in THREAD_VARS if v not in os.environ]
    for v in added:
        os.environ[v] = "1"
    try:
        yield
    finally:
        for v in added:
            os.environ.pop(v, None)


def _context() -> Any:
    try:
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(PRELOAD)  # missing modules are ignored by the forkserver
        return ctx
    except ValueError:  # pragma: no cover - platforms without forkserver
        return mp.get_context("spawn")


def _worker_main(conn: Any) -> None:
    """Worker loop: receive a Task, answer STARTED, send back its record; exit on None or a closed pipe."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's: it stops us, no tracebacks
    with contextlib.suppress(OSError):
        os.setpgid(0, 0)  # a group of our own: a timeout ends the helpers a step started along with us
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        try:
            conn.send(STARTED)
        except (BrokenPipeError, OSError):
            return
        rec = run_plant(task, progress=lambda stage: _tell(conn, (STAGE, stage)))
        try:
            conn.send(rec)
        except (BrokenPipeError, OSError):
            return


def _tell(conn: Any, msg: Any) -> None:
    """Send ``msg`` to the parent; a parent that is gone ends the plant's run at its next send."""
    with contextlib.suppress(BrokenPipeError, OSError):
        conn.send(msg)


class _Slot:
    """One worker process and the plant it is working on."""

    def __init__(self, ctx: Any):
        parent, child = ctx.Pipe(duplex=True)
        self.proc = ctx.Process(target=_worker_main, args=(child,), daemon=True, name="higs-batch-worker")
        with _single_threaded_children():
            self.proc.start()
        child.close()
        self.conn = parent
        self.task: Task | None = None
        self.given = 0.0
        self.started: float | None = None
        self.stage = ""

    def give(self, task: Task) -> None:
        self.task = task
        self.given = time.monotonic()
        self.started = None   # set when the worker answers STARTED
        self.stage = ""       # what the worker said it is doing (load, a step)
        self.conn.send(task)

    def deadline(self, timeout_s: float | None) -> float:
        """When this slot's plant is out of time (inf: never)."""
        if self.started is None:
            return self.given + START_LIMIT_S
        return math.inf if timeout_s is None else self.started + timeout_s

    def receive(self) -> tuple[dict[str, Any] | None, bool]:
        """``(record or None, pipe broken)`` after reading every message waiting on the pipe."""
        try:
            while self.conn.poll():
                msg = self.conn.recv()
                if msg == STARTED:
                    self.started = time.monotonic()
                elif isinstance(msg, tuple) and msg[:1] == (STAGE,):
                    self.stage = str(msg[1])
                else:
                    return msg, False
        except (EOFError, OSError):
            return None, True
        return None, False

    def stop(self, hard: bool) -> None:
        if hard:
            self._kill_group()
            self.proc.terminate()
            self.proc.join(2.0)
            if self.proc.is_alive():
                self.proc.kill()
        else:
            try:
                self.conn.send(None)
            except (BrokenPipeError, OSError):
                pass
        self.proc.join(2.0)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(1.0)
        self.conn.close()

    def _kill_group(self) -> None:
        """SIGKILL the worker's process group (the worker made itself its leader): the worker and
        the helper processes its steps started. Only while the worker runs (its pid is its own,
        the same check multiprocessing makes before it signals a process)."""
        pid = self.proc.pid
        if pid is None or self.proc.exitcode is not None:
            return
        with contextlib.suppress(OSError):
            if os.getpgid(pid) == pid:
                os.killpg(pid, signal.SIGKILL)


def run_local(tasks: Iterable[Task], jobs: int, timeout_s: float | None, on_result: OnResult) -> None:
    """Run every task on ``jobs`` worker processes; call ``on_result(record)`` as each finishes.

    A plant's ``timeout_s`` counts from the moment its worker has it (see the module docstring).
    """
    ctx = _context()
    pending = deque(tasks)
    slots: list[_Slot] = []
    try:
        while pending or any(s.task is not None for s in slots):
            # hand out work, starting workers lazily (never more than there are plants)
            for s in slots:
                if s.task is None and pending:
                    s.give(pending.popleft())
            while pending and len(slots) < jobs:
                s = _Slot(ctx)
                slots.append(s)
                s.give(pending.popleft())
            busy = [s for s in slots if s.task is not None]
            first = min(s.deadline(timeout_s) for s in busy)
            wait_s = None if first == math.inf else max(0.0, first - time.monotonic())
            handles = [s.conn for s in busy] + [s.proc.sentinel for s in busy]
            ready = set(wait(handles, timeout=wait_s))
            for i, s in enumerate(slots):
                if s.task is None:
                    continue
                task = s.task
                rec, broken = s.receive() if (s.conn in ready or s.proc.sentinel in ready) else (None, False)
                if rec is not None:
                    s.task = None
                    on_result(rec)
                    continue
                now = time.monotonic()
                if broken or s.proc.sentinel in ready:  # died without a result
                    s.proc.join(1.0)
                    code = s.proc.exitcode
                    s.task = None
                    s.stop(hard=True)
                    slots[i] = _Slot(ctx)
                    on_result(error_record(task, f"worker process died (exit code {code}) while "
                                                 f"running this plant", now - (s.started or s.given)))
                elif now >= s.deadline(timeout_s):
                    s.task = None
                    s.stop(hard=True)
                    slots[i] = _Slot(ctx)
                    if s.started is None:
                        on_result(error_record(task, f"worker process did not take this plant within "
                                                     f"{START_LIMIT_S:g} s; worker terminated", now - s.given))
                    else:
                        stage = f" in {s.stage}" if s.stage else ""
                        on_result(error_record(task, f"timed out after {timeout_s:g} s{stage} "
                                                     f"(--timeout-per-plant); worker terminated", now - s.started))
    finally:
        for s in slots:
            s.stop(hard=s.task is not None)


def run_inprocess(tasks: Iterable[Task], on_result: OnResult) -> None:
    """Run the tasks one after the other in this process (no timeout; for tests and debugging)."""
    for task in tasks:
        on_result(run_plant(task))


# ---------------------------------------------------------------- Dask
def run_plant_deadline(task: Task, timeout_s: float | None) -> dict[str, Any]:
    """:func:`run_plant` with a deadline enforced by waiting on a helper thread."""
    if timeout_s is None:
        return run_plant(task)
    import concurrent.futures as cf

    t0 = time.perf_counter()
    pool = cf.ThreadPoolExecutor(max_workers=1, thread_name_prefix="higs-plant")
    fut = pool.submit(run_plant, task)
    try:
        return fut.result(timeout=timeout_s)
    except cf.TimeoutError:
        return error_record(task, f"timed out after {timeout_s:g} s (--timeout-per-plant); on Dask "
                                  f"the step keeps running in its worker thread until it returns",
                            time.perf_counter() - t0)
    finally:
        pool.shutdown(wait=False)


def run_dask(tasks: Iterable[Task], scheduler: Any, timeout_s: float | None, on_result: OnResult) -> None:
    """Send one task per plant to a Dask scheduler (an address or a ``Client``)."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        from higs_cli.errors import ArgumentError

        raise ArgumentError("scheduler", "needs Dask, an optional extra: pip install 'higs[dask]'") from None

    own = not isinstance(scheduler, Client)
    client = connect(scheduler) if own else scheduler
    tasks = list(tasks)
    run_id = uuid.uuid4().hex[:8]  # keys unique per run: a shared cluster may hold older runs
    try:
        futures = {client.submit(run_plant_deadline, t, timeout_s, pure=False,
                                 key=f"higs-batch-{run_id}-{t.index}"): t for t in tasks}
        for fut in as_completed(futures):
            task = futures[fut]
            try:
                rec = fut.result()
            except Exception as exc:  # lost worker, unpicklable result, ...
                rec = error_record(task, f"Dask task failed: {type(exc).__name__}: {exc}")
            on_result(rec)
    finally:
        if own:
            client.close()


CONNECT_TIMEOUT_S = 10.0
_ADDRESS = r"^(?:(?:tcp|tls|ws|wss|ucx)://)?(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+)(?::(\d{1,5}))?/?$"


def check_address(address: Any) -> str:
    """A Dask scheduler address (``tcp://host:8786``, ``host:8786``), or an ArgumentError."""
    import re

    from higs_cli.errors import ArgumentError

    text = str(address).strip()
    m = re.match(_ADDRESS, text)
    if not m or (m.group(1) is not None and not 0 < int(m.group(1)) < 65536):
        raise ArgumentError("scheduler", f"expected an address like tcp://host:8786, got {text[:80]!r}")
    return text


def connect(address: Any, timeout_s: float = CONNECT_TIMEOUT_S) -> Any:
    """A Dask client on ``address``; a refused or unreachable scheduler is one ArgumentError
    after at most ``timeout_s`` seconds."""
    import logging

    from dask.distributed import Client

    from higs_cli.errors import ArgumentError

    text = check_address(address)
    quiet = [logging.getLogger(n) for n in ("distributed", "distributed.client", "distributed.comm")]
    levels = [lg.level for lg in quiet]
    for lg in quiet:
        lg.setLevel(logging.CRITICAL)  # our one line instead of Dask's retry log
    try:
        return Client(text, timeout=f"{timeout_s:g}s")
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).splitlines()[0][:160] if str(exc) else type(exc).__name__
        raise ArgumentError("scheduler", f"cannot connect to {text} within {timeout_s:g} s ({reason})") from None
    finally:
        for lg, lv in zip(quiet, levels):
            lg.setLevel(lv)

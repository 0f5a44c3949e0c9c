"""The Dask engine: a cluster, jobs submitted with retries, results as they complete.

By default a :class:`distributed.LocalCluster` of worker processes, one per
core, each with one Dask thread, whose compiled kernels share the cores out
(``FTP_THREADS`` = cores / workers, at least 1, unless set already);
``workers`` sets its size and ``scheduler`` connects to a running cluster
instead (``dask scheduler`` and ``dask worker ADDRESS`` on the command line;
the workers must see the same files: the robot files are read where a job
runs; start them with ``FTP_THREADS=1``, as the local cluster's are, unless
each has cores to spare). Jobs travel as plain data (a :class:`~ftp.task.Task` pickles) and are
keyed by their content hash, so that a job is never run twice at once.

A job whose worker dies is run again on another worker by the scheduler (up
to ``distributed.scheduler.allowed-failures`` times, 3 by default; then
:class:`distributed.KilledWorker`), and a job that raises is retried
``retries`` times; either way the caller gets one result per job: the value,
or the exception that ended it.

Connecting to ``scheduler`` is bounded: the TCP connect, the comm handshake
and the client's registration run under one deadline of
:data:`CONNECT_TIMEOUT_S` (a peer that accepts and stays silent, or answers
with garbage, is refused then), and every error on the way is an
:class:`~ftp.exceptions.FtpError` naming ``--scheduler``. A local cluster has
at most one worker per CPU of the machine.
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..exceptions import FtpError, one_line

if TYPE_CHECKING:
    from distributed import Client

__all__ = [
    "CONNECT_TIMEOUT_S",
    "DEFAULT_RETRIES",
    "Job",
    "check_cluster",
    "dask_client",
    "max_workers",
    "run_jobs",
]

#: Retries of a job that raises (a worker that dies is counted by the scheduler).
DEFAULT_RETRIES = 2
#: The one deadline of connecting to ``--scheduler``: TCP, handshake, registration [s].
CONNECT_TIMEOUT_S = 10.0
#: Longest excerpt of a connection error quoted in a message [characters].
_MAX_ERROR_CHARS = 200


@dataclass(frozen=True)
class Job:
    """One unit of work.

    Attributes:
        key: Its unique name on the cluster (a content hash).
        args: The arguments of the job's function (plain data).
    """

    key: str
    args: tuple[Any, ...]


def max_workers() -> int:
    """The most local workers: the machine's CPUs (:func:`os.cpu_count`)."""
    return os.cpu_count() or 1


def check_cluster(workers: int | None, scheduler: str | None) -> None:
    """Refuse a local cluster size below 1 or above :func:`max_workers`, or one with a scheduler.

    Raises:
        FtpError: Naming ``--workers`` and ``--scheduler``.
    """
    if workers is not None and workers < 1:
        raise FtpError(f"--workers must be at least 1 (got {workers})")
    most = max_workers()
    if workers is not None and workers > most:
        raise FtpError(
            f"--workers {workers}: more than the {most} CPUs of this machine (each worker "
            f"is a process that plans on a core of its own; valid: 1 to {most})"
        )
    if workers is not None and scheduler is not None:
        raise FtpError("--workers and --scheduler exclude each other (the cluster has its size)")


@contextlib.contextmanager
def dask_client(workers: int | None = None, scheduler: str | None = None) -> Iterator[Client]:
    """A Dask client: on a new local cluster, or on the cluster at ``scheduler``.

    Args:
        workers: Worker processes of the local cluster (default: one per
            core); not allowed with ``scheduler``.
        scheduler: Address of a running scheduler, e.g. ``tcp://10.0.0.1:8786``.

    Yields:
        The client; the local cluster is shut down on exit.

    Raises:
        FtpError: If ``workers`` is not positive, both are given, or the
            scheduler cannot be reached.
    """
    from distributed import Client, LocalCluster

    check_cluster(workers, scheduler)
    if scheduler is not None:
        client = _connect(scheduler)
        try:
            yield client
        finally:
            with contextlib.suppress(Exception):  # a peer gone bad cannot hang the exit
                client.close(timeout=CONNECT_TIMEOUT_S)
        return
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    size = workers or cores or 1
    # the kernels' threads share the cores out: FTP_THREADS, else cores per worker
    threads = os.environ.get("FTP_THREADS") or str(max(1, (cores or 1) // size))
    with (
        LocalCluster(
            n_workers=size,
            threads_per_worker=1,
            env={"FTP_THREADS": threads},
            processes=True,
            dashboard_address=":0",  # any free port: never a clash
            silence_logs=logging.ERROR,
        ) as cluster,
        Client(cluster) as client,
    ):
        yield client


def _connect(scheduler: str) -> Client:
    """A client of the scheduler at ``scheduler``, connected within :data:`CONNECT_TIMEOUT_S`.

    Raises:
        FtpError: If it is not an address, refuses, stays silent, or answers
            with something that is not Dask's protocol.
    """
    import dask
    from distributed import Client

    class _BoundedClient(Client):
        """A client whose start (connect, handshake, registration) has one deadline."""

        def start(self, **kwargs: Any) -> None:
            # distributed bounds the TCP connect, not the handshake read that
            # follows: the whole start runs under one deadline instead
            try:
                super().start(callback_timeout=CONNECT_TIMEOUT_S, **kwargs)
            except BaseException:
                with contextlib.suppress(Exception):  # the half-started client's loop
                    self.close(timeout=CONNECT_TIMEOUT_S)
                raise

    config = {  # tcp: the keepalive that drops a peer gone dead (distributed wants >= 11 s)
        "distributed.comm.timeouts.connect": f"{CONNECT_TIMEOUT_S}s",
        "distributed.comm.timeouts.tcp": f"{2 * CONNECT_TIMEOUT_S}s",
    }
    try:
        with dask.config.set(config):
            client = _BoundedClient(scheduler, timeout=CONNECT_TIMEOUT_S)
    except Exception as exc:  # refused, timed out, not an address, a garbled frame
        text = one_line(str(exc)) or "no reason given"
        if len(text) > _MAX_ERROR_CHARS:
            text = text[:_MAX_ERROR_CHARS] + "..."
        raise FtpError(
            f"--scheduler {scheduler}: cannot connect to a Dask scheduler there within "
            f"{CONNECT_TIMEOUT_S:g} s ({type(exc).__name__}: {text})"
        ) from None
    return client


def run_jobs(
    client: Client,
    function: Callable[..., Any],
    jobs: Sequence[Job],
    on_result: Callable[[Job, Any, BaseException | None], None],
    retries: int = DEFAULT_RETRIES,
) -> None:
    """Run ``function(*job.args)`` for every job; call ``on_result`` as each completes.

    Args:
        client: The Dask client.
        function: The job function (importable on the workers).
        jobs: The jobs (unique keys).
        on_result: Called in this process, once per job, in completion
            order, as ``on_result(job, value, None)`` or, when the job
            failed for good (it raised ``retries + 1`` times, or its workers
            kept dying), ``on_result(job, None, exception)``.
        retries: Retries of a job that raises.
    """
    from distributed import as_completed

    by_key = {job.key: job for job in jobs}
    futures = [
        client.submit(function, *job.args, key=job.key, retries=retries, pure=False) for job in jobs
    ]
    for future in as_completed(futures):
        job = by_key[future.key]
        try:
            value = future.result()
        except Exception as exc:  # the job's own error, KilledWorker, a lost connection
            on_result(job, None, exc)
        else:
            on_result(job, value, None)
        future.release()

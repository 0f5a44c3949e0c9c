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
"""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..exceptions import FtpError

if TYPE_CHECKING:
    from distributed import Client

__all__ = ["DEFAULT_RETRIES", "Job", "check_cluster", "dask_client", "run_jobs"]

#: Retries of a job that raises (a worker that dies is counted by the scheduler).
DEFAULT_RETRIES = 2


@dataclass(frozen=True)
class Job:
    """One unit of work.

    Attributes:
        key: Its unique name on the cluster (a content hash).
        args: The arguments of the job's function (plain data).
    """

    key: str
    args: tuple[Any, ...]


def check_cluster(workers: int | None, scheduler: str | None) -> None:
    """Refuse a local cluster size below 1, or a size given with a scheduler.

    Raises:
        FtpError: Naming ``--workers`` and ``--scheduler``.
    """
    if workers is not None and workers < 1:
        raise FtpError(f"--workers must be at least 1 (got {workers})")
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
        try:
            client = Client(scheduler, timeout=10)
        except (OSError, ValueError) as exc:  # refused, timed out, not an address
            raise FtpError(f"--scheduler {scheduler}: cannot connect ({exc})") from None
        try:
            yield client
        finally:
            client.close()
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

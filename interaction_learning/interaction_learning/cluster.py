"""Independent tasks on a Dask cluster (``dask.distributed``), results in task order.

The tuning grid (:class:`~interaction_learning.tuning.InteractionModelCV`) and the folds of
:func:`~interaction_learning.evaluation.evaluate` are independent, seeded computations; on a
cluster each one is a task. Results are always taken back in the order the tasks were made, so a
cluster run gives exactly the figures and the choice of a serial run.

    with connect("tcp://10.0.0.5:8786") as client:
        shared = client.scatter(data, broadcast=True)      # sent to each worker once
        for result in ordered_results(client, fn, shared, [(0,), (1,)]):
            ...

``scheduler`` is the address of a running scheduler (``dask scheduler`` on one machine,
``dask worker ADDRESS`` on the others, every machine with this project installed) or an
existing :class:`distributed.Client` (used as it is, not closed). An address that cannot be
reached is a :class:`ClusterError` naming it. No rclpy.
"""
from __future__ import annotations

import contextlib

__all__ = ["ClusterError", "connect", "ordered_results", "CONNECT_TIMEOUT_S"]

CONNECT_TIMEOUT_S = 10.0


class ClusterError(RuntimeError):
    """The Dask scheduler cannot be reached (the message names its address) or dask is absent."""


@contextlib.contextmanager
def connect(scheduler, timeout: float = CONNECT_TIMEOUT_S):
    """A :class:`distributed.Client` of ``scheduler`` (an address, or a Client passed through)."""
    try:
        from distributed import Client
    except ImportError as exc:     # not installed on this machine
        raise ClusterError(f"a Dask scheduler was given ({scheduler}) but dask.distributed is not "
                           f"installed ({exc})") from None
    if isinstance(scheduler, Client):
        yield scheduler
        return
    address = str(scheduler)
    try:
        client = Client(address, timeout=f"{float(timeout)}s", set_as_default=False)
    except Exception as exc:  # OSError, TimeoutError, ValueError for a malformed address
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise ClusterError(f"cannot reach the Dask scheduler at {address} within {timeout:g} s "
                           f"({text})") from None
    try:
        yield client
    finally:
        client.close()


def ordered_results(client, fn, shared, calls):
    """Yield ``fn(shared, *args)`` for each ``args`` of ``calls``, computed on the cluster, in
    the order of ``calls`` (each as soon as it and the ones before it are done)."""
    futures = [client.submit(fn, shared, *args, pure=False) for args in calls]
    try:
        for f in futures:
            yield f.result()
    finally:
        for f in futures:
            f.cancel()

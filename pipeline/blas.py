"""BLAS on one thread for the small dense algebra of this package.

The matrices here have tens to a few hundred rows. For them OpenBLAS's threads cost more than
they gain, and when the machine's cores are already busy (two pytest workers, a Sobol study's
worker processes, a Dask worker per core) they cost far more: each small product waits for a
thread the busy cores do not give it. Parallel work in ballast is by processes, so each keeps
one BLAS thread.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from typing import TypeVar

from threadpoolctl import ThreadpoolController

F = TypeVar("F", bound=Callable)


@functools.cache
def _controller() -> ThreadpoolController:
    return ThreadpoolController()


def single_blas_thread():
    """A context manager that limits BLAS to one thread inside it."""
    return _controller().limit(limits=1, user_api="blas")


def one_blas_thread(func: F) -> F:
    """Decorate ``func`` to run with BLAS limited to one thread (restored afterwards)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with single_blas_thread():
            return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]

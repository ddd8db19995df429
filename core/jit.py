"""numba's njit with an on-disk cache, typed for mypy: compiled once per checkout, then loaded in ~0.1 s."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, TypeVar, cast

import numba

F = TypeVar("F", bound=Callable[..., Any])


def jit(fn: F) -> F:
    return cast(F, numba.njit(cache=True, fastmath=False)(fn))


def jit_nogil(fn: F) -> F:
    """`jit` that releases the GIL while the kernel runs: for kernels long enough that other threads
    should run meanwhile."""
    return cast(F, numba.njit(cache=True, fastmath=False, nogil=True)(fn))

"""Marks functions that compiled kernels may call, without importing numba here.

The physics modules decorate their kernel-callable functions with
:func:`jitable`; :mod:`wmrsim.sim.kernels`, when it is first imported, registers
each of them with :func:`numba.extending.register_jitable`. Until then the
functions are plain Python, and a run that never needs the compiled path
never pays for importing numba.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

F = TypeVar("F", bound=Callable[..., object])

#: Every function marked with :func:`jitable`, in definition order.
JITABLE: list[Callable[..., object]] = []


def jitable(function: F) -> F:
    """Mark ``function`` as callable from compiled kernels; return it unchanged."""
    JITABLE.append(function)
    return function

"""Compile plain ``*_math`` functions, and loop bodies that call them, for one backend.

A ``*_math`` function is undecorated Python so that it can be tested without numba and compiled by
each backend (``numba.njit(inline="always")`` on the CPU, ``numba.cuda.jit(device=True)`` on the
GPU). A function that calls other such functions finds its callees in its module's globals, where
they are plain Python; numba needs the compiled ones. ``compile_composite`` compiles a copy of the
function whose globals name the backend's compiled callees, so a composite (a pair force made of
terms, the body of a kernel loop) is written once and compiled by each backend.
"""

from __future__ import annotations

import types
from collections.abc import Callable, Iterable


def compile_composite(function: Callable, decorator: Callable, compiled: dict) -> Callable:
    """``decorator`` applied to a copy of ``function`` whose globals map the names in ``compiled``
    to the backend's compiled callees (the original function is left as it is).

    Args:
        function: an undecorated function of a ``*_math`` or loop-body module.
        decorator: the backend's compiler, e.g. ``numba.njit(inline="always", cache=True)``.
        compiled: callee name -> compiled callee.
    """
    namespace = dict(function.__globals__)
    namespace.update(compiled)
    clone = types.FunctionType(function.__code__, namespace, function.__name__,
                               function.__defaults__, function.__closure__)
    clone.__qualname__ = function.__qualname__
    clone.__doc__ = function.__doc__
    clone.__module__ = function.__module__
    return decorator(clone)


def compile_in_order(decorator: Callable, functions: Iterable[Callable],
                     compiled: dict | None = None) -> dict:
    """Compile ``functions`` callees first: each one sees the compiled versions of those before it.

    Args:
        decorator: the backend's compiler.
        functions: undecorated functions, every callee listed before its callers.
        compiled: already compiled callees (name -> compiled) the functions may also call.

    Returns:
        name -> compiled function, ``compiled`` included.
    """
    table = dict(compiled or {})
    for function in functions:
        table[function.__name__] = compile_composite(function, decorator, table)
    return table

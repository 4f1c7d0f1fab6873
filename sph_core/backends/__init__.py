"""Loop shells that lift the scalar physics of ``*_math.py`` to whole particle sets."""

import types


def compile_composite(function, decorator, compiled: dict):
    """Compile a ``*_math`` function that calls other ``*_math`` functions.

    The undecorated ``function`` looks its callees up in its module's globals, where they are plain
    Python; numba needs the compiled versions. This returns ``decorator`` applied to a copy of
    ``function`` whose globals map each callee name in ``compiled`` to the backend's compiled
    callee, so the composite is written once (in ``*_math``) and compiled by each backend.
    """
    namespace = dict(function.__globals__)
    namespace.update(compiled)
    clone = types.FunctionType(function.__code__, namespace, function.__name__,
                               function.__defaults__, function.__closure__)
    clone.__qualname__ = function.__qualname__
    clone.__doc__ = function.__doc__
    clone.__module__ = function.__module__
    return decorator(clone)

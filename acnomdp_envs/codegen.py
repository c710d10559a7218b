"""Functions compiled from source text: the hot paths specialised at construction.

A few kernels are written once as statements (the payment table,
:data:`acnomdp_envs.accounting.PAY_SOURCE`) and compiled both into their class's method
and into the flat single-env steps of :mod:`acnomdp_envs.decision`, where a Python call
per kernel would cost more than the kernel. The source of every compiled function is
registered with :mod:`linecache`, so tracebacks show its lines.
"""

from __future__ import annotations

import itertools
import linecache
import textwrap
from collections.abc import Callable
from typing import Any

_counter = itertools.count()


def compile_function(
    name: str,
    params: str,
    body: str,
    namespace: dict[str, Any],
    doc: str | None = None,
    qualname: str | None = None,
) -> Callable[..., Any]:
    """``def name(params): body``, compiled with ``namespace`` as its globals.

    Example:
        >>> add = compile_function("add", "a, b=1", "return a + b + c\\n", {"c": 10})
        >>> add(1), add(1, 2)
        (12, 13)
    """
    source = f"def {name}({params}):\n{textwrap.indent(body, '    ')}"
    filename = f"<acnomdp_envs generated {name} #{next(_counter)}>"
    linecache.cache[filename] = (len(source), None, source.splitlines(True), filename)
    exec(compile(source, filename, "exec"), namespace)
    # Popped: a function held by its own globals is a reference cycle, which would leave
    # everything the namespace holds (a base env) to the cyclic GC.
    function: Callable[..., Any] = namespace.pop(name)
    function.__doc__ = doc
    function.__qualname__ = qualname or name
    function.__module__ = namespace.get("__name__", __name__)
    return function

"""Reading a traced program in tests and debugging aids: its equations, sub-programs included."""

from __future__ import annotations

from typing import Any, Iterator


def equations(jaxpr: Any) -> Iterator[Any]:
    """Every equation of ``jaxpr`` (a ``Jaxpr`` or ``ClosedJaxpr``) in order, each followed by
    those of its sub-programs (``cond`` branches, ``while`` / ``scan`` bodies, ``pjit``, ...)."""
    for eqn in getattr(jaxpr, "jaxpr", jaxpr).eqns:
        yield eqn
        for value in eqn.params.values():
            for sub in value if isinstance(value, (list, tuple)) else [value]:
                inner = getattr(sub, "jaxpr", sub)
                if hasattr(inner, "eqns"):
                    yield from equations(inner)


def primitive_names(jaxpr: Any) -> list[str]:
    """The primitive name of every equation of :func:`equations`."""
    return [eqn.primitive.name for eqn in equations(jaxpr)]

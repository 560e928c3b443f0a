"""Reading a traced program in tests: which primitives it runs, sub-programs included."""

from __future__ import annotations

from typing import Any


def primitive_names(jaxpr: Any) -> list[str]:
    """Every equation's primitive name in ``jaxpr`` (a ``Jaxpr`` or ``ClosedJaxpr``), walking
    into the sub-programs of ``cond``, ``while``, ``scan``, ``pjit`` and the like, in order."""
    jaxpr = getattr(jaxpr, "jaxpr", jaxpr)
    found = []
    for eqn in jaxpr.eqns:
        found.append(eqn.primitive.name)
        for value in eqn.params.values():
            for sub in value if isinstance(value, (list, tuple)) else [value]:
                inner = getattr(sub, "jaxpr", sub)
                if hasattr(inner, "eqns"):
                    found += primitive_names(inner)
    return found

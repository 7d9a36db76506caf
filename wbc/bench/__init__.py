"""Benchmark sections for ``wbc bench``.

A section is a module ``wbc.bench.<name>`` with a function
``run(quick: bool = False) -> dict`` that prints a human-readable table (to
stderr when JSON is requested) and returns the figures as a JSON-able dict.
Register it in SECTIONS below.  Benchmarks print figures; they never assert
timings (timed tests flake on a noisy machine).
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Any

#: section name -> module under wbc.bench
SECTIONS: dict[str, str] = {
    "tick": "wbc.bench.tick",
    "learning": "wbc.bench.learning",
    "world": "wbc.bench.world",
    "perception": "wbc.bench.perception",
    "sweep": "wbc.bench.sweep",
    "soak": "wbc.bench.soak",
}

#: sections run only when named (``wbc bench soak``): they take minutes by design
ON_REQUEST: frozenset[str] = frozenset({"soak"})


def available() -> list[str]:
    """Sections whose module is importable (later issues add theirs)."""
    out = []
    for name, mod in SECTIONS.items():
        if importlib.util.find_spec(mod) is not None:
            out.append(name)
    return out


def default_sections() -> list[str]:
    """What ``wbc bench`` runs with no section named: the available ones but
    :data:`ON_REQUEST`."""
    return [n for n in available() if n not in ON_REQUEST]


def run_section(name: str, quick: bool = False, **options: Any) -> dict[str, Any]:
    """Run section ``name``; ``options`` are its own (``minutes`` of ``soak``)."""
    module = importlib.import_module(SECTIONS[name])
    return module.run(quick=quick, **options)

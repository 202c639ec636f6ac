"""Objective evaluation: metrics, the baseline registry, the evaluation and transfer runs, reports.

The modules are imported by name (``lipgl.eval.run``, ...); this package re-exports nothing.
"""

__all__: list[str] = []

"""The ``lipgl`` command line: argparse over the public API (:func:`main`; :func:`run` is the
program itself)."""

from lipgl.cli.main import main, run

__all__ = ["main", "run"]

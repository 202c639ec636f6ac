"""The ``lipgl`` command line: argparse over the public API (:func:`main`)."""

from lipgl.cli.main import main

__all__ = ["main"]

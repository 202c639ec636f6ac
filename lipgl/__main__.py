"""``python -m lipgl``: the same as the ``lipgl`` command."""

from lipgl._program import run

run()

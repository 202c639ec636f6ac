"""``python -m lipgl.cli``: the same as the ``lipgl`` command."""

from lipgl.cli.main import run

run()

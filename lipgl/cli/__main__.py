"""``python -m lipgl.cli``: the same as the ``lipgl`` command."""

import sys

from lipgl.cli.main import main

sys.exit(main())

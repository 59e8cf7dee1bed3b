"""``python -m stewart_uq.cli``: the ``stewart-uq`` command."""

import sys

from . import console_main

sys.exit(console_main())

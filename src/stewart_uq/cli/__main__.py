"""``python -m stewart_uq.cli``: the ``stewart-uq`` command."""

import sys

from . import main

sys.exit(main())

"""``python -m medoe``: the command line (``medoe``) without an installed entry point, e.g. from a checkout on
PYTHONPATH (the GPU check runs medoe so)."""

import sys

from .cli import main

sys.exit(main())

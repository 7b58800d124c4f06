"""``python -m rpgeom``: the rpgeom command."""

import sys

from .cli import main

sys.exit(main())

"""``python -m rpgeom``: the rpgeom command."""

import sys

from rpgeom.app.cli import main

sys.exit(main())

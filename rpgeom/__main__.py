"""``python -m rpgeom``: the rpgeom command."""

import sys

from rpgeom.app.console import main

sys.exit(main())

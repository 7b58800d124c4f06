"""``python -m rpgeom``: the rpgeom command."""

from rpgeom.app.console import run

run()

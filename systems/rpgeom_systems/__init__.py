"""rpgeom's plug-in systems, found through the ``rpgeom.systems`` entry-point group.

Each module defines ``build(**options_and_parameters) -> MetriplecticSystem``;
``template.py`` is an annotated starting point for a new one.
"""

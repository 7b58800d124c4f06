"""Sphinx configuration for the rpgeom documentation.

Build with ``sphinx-build -W -b html docs docs/_build/html`` (or ``tox -e docs``).
"""

from __future__ import annotations

import os
import sys

# The package is normally installed editable; this makes a plain checkout build too.
ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), ".."))
for path in (ROOT, os.path.join(ROOT, "systems")):
    if path not in sys.path:
        sys.path.insert(0, path)

import rpgeom  # noqa: E402

project = "rpgeom"
author = "the rpgeom developers"
copyright = "the rpgeom developers"
release = rpgeom.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    # MathJax 3 shipped inside the package and copied into _static, so formulas render
    # with no network (the docs are read offline; Sphinx's default loads it from a CDN).
    "sphinx-mathjax-offline",
    # the tutorial notebook, executed at build time (it is stored without outputs); myst-nb
    # rather than nbsphinx because it needs no pandoc binary, only PyPI packages
    "myst_nb",
    # the command-line reference (cli_reference.rst) is generated from the argparse parser
    "sphinxarg.ext",
]
nb_execution_mode = "auto"
nb_execution_timeout = 300
nb_execution_raise_on_error = True

# numpy-style docstrings only
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
# A "Warnings" heading in a module docstring (rpgeom.compile.codegen) is an ordinary section of
# prose there; render it as a rubric instead of an admonition that would swallow the
# section titles that follow it.
napoleon_custom_sections = ["Warnings"]

autodoc_member_order = "bysource"
autodoc_typehints = "signature"
autodoc_default_options = {"members": True, "show-inheritance": True}

nitpicky = False
exclude_patterns = ["_build", "Thumbs.db", ".DS_Store", "**.ipynb_checkpoints"]
templates_path: list[str] = []

html_theme = "alabaster"
html_title = f"rpgeom {release}"
html_static_path: list[str] = []

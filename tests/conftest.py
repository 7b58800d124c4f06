"""Pytest configuration for the test suite: fixtures only.

Shared plain helpers (algebra cases, metrics, independent hand computations, the
hand-built CasADi systems, cached registry systems) live in ``tests/helpers.py``; test
modules import them with ``from helpers import ...``. This file is never imported as a
module. No suite-wide fixture is needed today: the fixtures are module-local.
"""

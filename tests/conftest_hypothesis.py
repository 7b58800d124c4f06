"""Hypothesis profiles for the property-based tests (imported by those test modules).

Not a pytest conftest (``tests/conftest.py`` belongs to the geometry tests); the
property modules import this module, which registers two profiles and loads the one
named by the environment variable ``HYPOTHESIS_PROFILE`` (default ``"ci"``):

``ci``        10 examples per property (2-5 for the expensive ones, see
              :func:`examples`), no deadline. The default, run by the README's quick
              command (its first example is always the simplest one); the two
              property modules take ~40 s of CPU together.
``thorough``  300 examples per property (the expensive ones 40-300), run by .ci/run
              step 3.

Usage::

    HYPOTHESIS_PROFILE=thorough pytest tests/test_properties.py tests/test_codegen_differential.py

Both profiles keep the example database (so a failure is replayed first on the next
run) and print the reproduction blob of a failing example.
"""

from __future__ import annotations

import os

from hypothesis import HealthCheck, settings

PROFILES = {"ci": 10, "thorough": 300}

for _name, _n in PROFILES.items():
    settings.register_profile(
        _name,
        max_examples=_n,
        deadline=None,
        print_blob=True,
        # Exact symbolic checks take 10 ms - 1 s per example, and composite strategies
        # reject singular basis changes and (for invalid tables) perturbations that
        # happen to keep the Jacobi identity.
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    )

PROFILE_NAME = os.environ.get("HYPOTHESIS_PROFILE", "ci")
if PROFILE_NAME not in PROFILES:
    raise RuntimeError(f"HYPOTHESIS_PROFILE={PROFILE_NAME!r}: expected one of {sorted(PROFILES)}")
settings.load_profile(PROFILE_NAME)


def examples(ci: int, thorough: int) -> settings:
    """Settings with an explicit example count per profile (for the expensive properties)."""
    return settings(max_examples=ci if PROFILE_NAME == "ci" else thorough)


def default_examples() -> int:
    return PROFILES[PROFILE_NAME]

"""2-D Euler on the sphere in Zeitlin's su(N) truncation, with metriplectic relaxation.

One concept per module: :mod:`~rpgeom.euler2d.hoppe_yau` (the fuzzy-sphere Laplacian),
:mod:`~rpgeom.euler2d.initial` (initial vorticities), :mod:`~rpgeom.euler2d.dissipation`
(the dissipative field from rpgeom's operator curvature), :mod:`~rpgeom.euler2d.zeitlin`
(the model: energy, entropy, Casimirs, fields), :mod:`~rpgeom.euler2d.integrators`
(implicit and isospectral midpoint), :mod:`~rpgeom.euler2d.evolution` (runs) and
:mod:`~rpgeom.euler2d.render` (pictures on the sphere). See docs/field_theory.rst.
"""

"""Geometric paths: ``cartesian`` (lines and arcs by arc length, seed ch. 3) and ``joint``
(Fourier-series joint paths of seed §2.5)."""

"""Synthetic footage with exact ground truth: any camera, crowd or crop, for tests and benchmarks.

:mod:`.clip` renders a clip and its truth; :mod:`.creature` is the walking quadruped; :mod:`.scene`
the camera, floor and rasteriser.
"""

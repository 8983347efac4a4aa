"""Synthetic footage with exact ground truth: any camera, crowd or crop, for tests and benchmarks.

:mod:`.clip` renders a clip and its truth; :mod:`.topdown` clips seen from above (a grey arena
mouse with a fur rim among them); :mod:`.crowd` several creatures whose blobs cross;
:mod:`.oblique` one creature walking toward, away from and across the elevated camera (telling camera
models apart); :mod:`.creature` is the walking quadruped; :mod:`.scene` the camera, floor and rasteriser.
"""

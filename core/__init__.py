"""Video Sprites core: footage to sprites, transitions, optimization.

No bpy and no mathutils anywhere under this package (a test proves it); numpy,
scipy and OpenCV only. Usable from pipelines, farms and notebooks.
"""

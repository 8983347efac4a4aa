"""Playing a solution back: baked image sequences with contact shadows (paper Section 6).

:mod:`.bake` writes one actor's sprites as PNGs; :mod:`.dissolve` softens the frame after a jump.
"""

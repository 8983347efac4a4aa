"""The animation spec: what the artist asks for, before any search (Sections 4 and 5).

:mod:`.parse` turns a JSON spec into typed constraints (location 5.1, path 5.2, collision 5.3,
frame 5.4, length and speed); :mod:`.resolve` opens the libraries the spec names.
"""

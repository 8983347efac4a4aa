"""Files: atomic writes, npy streams, the sprite library and its folder layout, transitions, tags.

Everything the pipeline reads or writes on disk, and nothing of how it is computed: the library
(Section 2's sprites), the transition store (Section 3's sparse costs), the pose tags (Section
5.4's groups) and the solution file. Writes are atomic (:mod:`core.io.atomic`); no pickle anywhere.
"""

"""Sprite extraction (paper Section 2) and perspective correction (Section 2.1).

Footage is read (:mod:`.footage`), keyed against green or a background model (:mod:`.keying`;
:mod:`.mosaic` for a camera that moves), split into subjects (:mod:`.subjects`), placed on the
ground by a camera model (:mod:`.camera`, :mod:`.calibration`, :mod:`.billboard`) and streamed into
a library by :func:`.extract.extract`.
"""

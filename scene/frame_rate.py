"""The scene's frame rate against the footage's: one rule for every place that compares them.

A scene and its libraries must run at the same rate, or every time in a spec
(windows, lengths, speeds) would be silently off. Rates agree within a
thousandth (29.97 and 30 do not: 30 frames in 1,000 would drift).
"""

from ..core.errors import VideoSpritesError

__all__ = ["TOLERANCE", "scene_fps", "rates_agree", "render_rate", "fmt_fps"]

#: relative difference below which two rates count as the same
TOLERANCE = 1e-4


def scene_fps(scene):
    """Frames per second of ``scene`` (``render.fps / render.fps_base``)."""
    return scene.render.fps / scene.render.fps_base


def rates_agree(a, b):
    """Whether two frame rates are the same for timing purposes."""
    return abs(float(a) - float(b)) <= TOLERANCE * max(float(a), float(b))


def render_rate(fps):
    """``(render.fps, render.fps_base)`` that make a scene run at ``fps`` frames per second.

    Blender's rate is ``fps / fps_base`` with an integer ``fps``: 25 is (25, 1),
    NTSC's 30000/1001 is (30, 1.001).
    """
    fps = float(fps)
    if not fps > 0:
        raise VideoSpritesError(f"frame rate {fps} is not positive")
    whole = max(1, round(fps))
    return whole, whole / fps


def fmt_fps(fps):
    """A rate as people write it: 30, 29.97, 12.5."""
    return f"{fps:.4g}"

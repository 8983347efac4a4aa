"""The shared open-field mouse through the add-on's operators, with their defaults (issue 22).

As a new user would: Import Footage with a known length (0.5 m across the box's inner width),
Find Transitions, Match Frame Rate, Footage Camera, Add Sprite Actor at the box's centre, New Path (a circle of a
third of the box's smaller extent), Solve, Bake, the footage's background as the plate, and one
Cycles frame at the footage's size (five frames here, for the heading's median). The rendered mouse must show where its actor stands, at the
footage mouse's size, heading the way it walks, and Figure 7a must be met.

Only the first :data:`STOP` frames of the clip are imported (Import Footage's Stop), so that the
library (mirrored and quarter-turned by default: eight sprites a frame) fits the CI budget;
``bench/bench_mouse_footage.py`` prints the same figures for the whole clip. Skips without
``../shared/footage``.
"""

import importlib
import os

import cv2
import numpy as np
import pytest

import bpy

pytestmark = [pytest.mark.slow, pytest.mark.footage]

FOOTAGE = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "footage",
                                       "openfield_mouse.mp4"))
#: the box's inner walls on row 240 of the footage (x = 12 and x = 618): 0.5 m apart
BETWEEN = (12.0, 240.0, 618.0, 240.0)
#: the box's inner floor, pixels: x0, y0, x1, y1
BOX = (12.0, 48.0, 618.0, 468.0)
STOP = 600
DARK = 40.0  # grey levels below the background: the mouse's dark area


def _mod(addon, name):
    return importlib.import_module(f"{addon.__name__}.{name}")


def _grey(img):
    return img[..., :3].astype(np.float32).mean(axis=-1)


def _dark_blob(frame_grey, plate_grey):
    """The largest blob at least DARK levels below the plate: ``(mask, centroid, axis angle in degrees)``."""
    dark = (plate_grey - frame_grey >= DARK).astype(np.uint8)
    n, lab, stats, cents = cv2.connectedComponentsWithStats(dark, connectivity=8)
    assert n > 1, "no dark blob"
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    mask = lab == k
    # the body's axis, without the thin tail
    body = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN,
                            cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (9, 9)))
    m = cv2.moments(body, binaryImage=True)
    angle = 0.5 * np.degrees(np.arctan2(2 * m["mu11"], m["mu20"] - m["mu02"]))
    return mask, cents[k], angle


def _axis_gap(a, b):
    """Smallest angle between two undirected axes, degrees."""
    d = abs((a - b) % 180.0)
    return min(d, 180.0 - d)


@pytest.fixture(scope="module")
def footage():
    if not os.path.exists(FOOTAGE):
        pytest.skip(f"{FOOTAGE} not present (the shared footage folder is optional)")
    return FOOTAGE


def test_mouse_walks_the_circle_where_its_actor_stands(addon, footage, tmp_path):
    scene = bpy.context.scene
    bpy.ops.wm.save_as_mainfile(filepath=str(tmp_path / "mouse.blend"))
    assert bpy.ops.video_sprites.import_footage(filepath=footage, library_dir=str(tmp_path / "libs"),
                                                known_length=0.5, between=BETWEEN, stop=STOP) == {"FINISHED"}
    item = scene.video_sprites.libraries[0]
    lib = _mod(addon, "core.io.library").load_library(bpy.path.abspath(item.path))
    assert lib.manifest["turns"] == 4 and lib.mirrored.any(), "top-down footage: quarter turns and mirror"
    assert bpy.ops.video_sprites.find_transitions() == {"FINISHED"}
    assert bpy.ops.video_sprites.match_frame_rate() == {"FINISHED"}  # the panel offers it: 24 -> 30 fps
    assert bpy.ops.video_sprites.camera_from_file(from_library=True) == {"FINISHED"}
    cam = _mod(addon, "core.extraction.camera").Camera.from_json(lib.camera)
    assert (scene.render.resolution_x, scene.render.resolution_y) == (640, 480)

    centre_px = np.array([(BOX[0] + BOX[2]) / 2, (BOX[1] + BOX[3]) / 2])
    centre = cam.pixel_to_ground(centre_px[None])[0]
    smaller = min(BOX[2] - BOX[0], BOX[3] - BOX[1]) * float(cam.metres_per_pixel_at(centre))
    radius = smaller / 3
    # New Path's circle sets off from the actor along +x, its centre a radius ahead in +y: the actor
    # stands a radius below the box's centre, so that the circle lies inside the box
    scene.cursor.location = (float(centre[0]), float(centre[1] - radius), 0.0)
    assert bpy.ops.video_sprites.add_actor() == {"FINISHED"}
    actor = bpy.context.active_object
    assert bpy.ops.video_sprites.add_path(shape="CIRCLE", size=radius) == {"FINISHED"}
    # the mouse walks about 8 cm/s: New Path gave the actor the frames the circle takes at that pace
    assert actor.video_sprites_actor.max_length > scene.frame_end - scene.frame_start + 1
    assert bpy.ops.video_sprites.solve() == {"FINISHED"}

    sol = _mod(addon, "scene.apply_solution").stored_solution(scene)
    assert sol.unmet == [], (sol.unmet, [(r.name, r.cost, r.reason) for r in scene.video_sprites.costs])

    assert bpy.ops.video_sprites.bake() == {"FINISHED"}
    assert bpy.ops.video_sprites.set_plate(from_library=True) == {"FINISHED"}
    track = sol.actor(actor.name)
    pos = np.asarray(track.positions, float)
    speed = np.linalg.norm(np.gradient(pos, axis=0), axis=1)
    # five frames well inside the sequence where the mouse walks, a second or more apart
    picks = []
    for k in np.argsort(-speed):
        if 5 <= k < len(pos) - 5 and all(abs(k - j) >= 30 for j in picks):
            picks.append(int(k))
        if len(picks) == 5:
            break
    picks.sort()
    render = _mod(addon, "scene.render")
    render.configure_render(scene, "CYCLES", samples=16, percentage=100)
    paths = render.render_frames(scene, str(tmp_path / "render"), frames=[int(track.frames[k]) for k in picks])
    plate = _grey(cv2.imread(os.path.join(bpy.path.abspath(item.path), "background.png")))
    reader = _mod(addon, "core.extraction.footage").open_footage(footage)
    sources = dict(reader.frames_at(sorted({int(lib.source_frame[int(track.sprites[k])]) for k in picks})))
    offsets, ratios, turned, gaps = [], [], [], []
    turns, n = int(lib.manifest["turns"]), int(lib.manifest["count_original"])
    for k, path in zip(picks, paths):
        img = cv2.imread(path)
        assert img.shape[:2] == (480, 640)
        shown, shown_at, shown_axis = _dark_blob(_grey(img), plate)
        # where its actor stands
        ground_px = cam.project(np.array([[pos[k][0], pos[k][1], 0.0]]))[0]
        offsets.append(float(np.linalg.norm(shown_at - ground_px)))
        # at the footage mouse's size, in the source frame of the sprite it shows
        sprite = int(track.sprites[k])
        seen, _, seen_axis = _dark_blob(_grey(sources[int(lib.source_frame[sprite])]), plate)
        ratios.append(float(shown.sum() / seen.sum()))
        # heading as the footage showed it, turned and mirrored as the sprite's copy is: a quarter turn
        # turns the body's axis by 90 degrees, a mirror (left-right) negates it
        mirrored = sprite >= turns * n
        axis = seen_axis + 90.0 * ((sprite - turns * n if mirrored else sprite) // n)
        turned.append(_axis_gap(shown_axis, -axis if mirrored else axis))
        # heading the way it walks: its body's axis along its direction of travel (in the picture)
        step = pos[min(k + 5, len(pos) - 1)] - pos[max(k - 5, 0)]
        ahead = cam.project(np.array([[*(pos[k] + step), 0.0]]))[0] - ground_px
        gaps.append(_axis_gap(shown_axis, np.degrees(np.arctan2(ahead[1], ahead[0]))))
    st = sol.stats
    print(f"\nsolve: {st.get('elapsed_s', 0):.1f} s, start {st.get('start')}, stopped by {st.get('stopped')}, "
          f"{track.length if hasattr(track, 'length') else len(pos)} frames; path: "
          f"{[(c['type'], round(c['cost'], 2)) for c in sol.costs]}")
    print(f"frames {[int(track.frames[k]) for k in picks]}: centroid off its ground point by "
          f"{np.round(offsets, 2).tolist()} px; dark area {np.round(ratios, 3).tolist()} of the footage's; "
          f"body axis off the footage's (turned, mirrored) by {np.round(turned, 1).tolist()} and off the "
          f"direction of travel by {np.round(gaps, 1).tolist()} degrees")
    assert max(offsets) <= 3.0, offsets
    assert 0.85 <= np.median(ratios) <= 1.15 and min(ratios) >= 0.8, ratios
    assert max(turned) <= 15.0, turned
    # The footage mouse's own body axis is 17-20 degrees (median) off its direction of travel in its
    # fastest sprites (it wiggles as it walks, and turns its head), so the render cannot be closer
    # than that; a sprite turned a quarter the wrong way would be about 90 degrees off.
    assert np.median(gaps) <= 45.0, gaps

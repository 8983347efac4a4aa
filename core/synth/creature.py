"""The synthetic creature of :mod:`core.synth.clip`: body plan, gait and wandering.

A small quadruped (think of a dog) made of ellipsoids (torso, chest, neck,
head, snout, ears, tail) and four two-segment legs. Body coordinates: metres,
``x`` forward, ``y`` to the creature's left, ``z`` up, origin on the ground
under the body centre. World coordinates follow :mod:`core.extraction.camera` (ground
``z = 0``, ``z`` up).

:class:`Walker` decides where the creature goes (walk, run, stop, turn, steer
back toward the middle of the view); :func:`pose` turns one motion sample into
world-space geometry.
"""

import math

import numpy as np

__all__ = ["LEGS", "PARTS", "FootPlanter", "PART_NAMES", "PART_COLOURS", "PART_HIGHLIGHT", "Walker", "pose",
           "dimensions", "gait_parameters",
           "WALK_SPEED", "RUN_SPEED", "STOP_SPEED", "RUN_THRESHOLD"]

#: leg order used everywhere (truth ``stance`` and ``feet`` lists)
LEGS = ("left_fore", "right_fore", "left_hind", "right_hind")

WALK_SPEED = 0.45  # m/s
RUN_SPEED = 1.35  # m/s
#: a frame's ``state`` is "stop" below this forward speed (m/s)
STOP_SPEED = 0.02
#: ... and "run" at or above this one (where the gait is more trot than walk)
RUN_THRESHOLD = 0.85

# Colours are BGR and never green-dominant (G < R everywhere) so that green
# keying can never eat the creature.
BODY = (42, 72, 138)
BODY_DARK = (30, 46, 88)
HEAD = (62, 104, 176)
DARK = (32, 38, 58)
TAIL = (36, 60, 112)
LEG_NEAR = (34, 52, 96)
LEG_FAR = (26, 40, 74)

NECK_PIVOT = np.array([0.27, 0.0, 0.42])
TAIL_PIVOT = np.array([-0.29, 0.0, 0.42])

#: (name, group, centre, semi-axes, pitch in radians (nose up), BGR, highlight)
#: group: "body" (rigid), "head" (turns with the head), "tail" (wags)
PARTS = (
    ("torso", "body", (-0.03, 0.0, 0.34), (0.29, 0.125, 0.115), 0.0, BODY, True),
    ("saddle", "body", (-0.07, 0.0, 0.372), (0.17, 0.1, 0.075), 0.0, BODY_DARK, False),
    ("chest", "body", (0.16, 0.0, 0.35), (0.15, 0.13, 0.135), 0.0, BODY, True),
    ("neck", "head", (0.30, 0.0, 0.45), (0.11, 0.07, 0.085), math.radians(50), BODY, False),
    ("head", "head", (0.38, 0.0, 0.55), (0.10, 0.08, 0.08), math.radians(-5), HEAD, True),
    ("snout", "head", (0.47, 0.0, 0.52), (0.065, 0.045, 0.042), math.radians(-10), DARK, False),
    ("left_ear", "head", (0.36, 0.055, 0.625), (0.025, 0.02, 0.045), math.radians(-15), DARK, False),
    ("right_ear", "head", (0.36, -0.055, 0.625), (0.025, 0.02, 0.045), math.radians(-15), DARK, False),
    ("tail", "tail", (-0.39, 0.0, 0.47), (0.13, 0.03, 0.03), math.radians(-35), TAIL, False),
)

#: hip positions in body coordinates, in :data:`LEGS` order
HIPS = np.array([[0.17, 0.075, 0.31], [0.17, -0.075, 0.31],
                 [-0.21, 0.075, 0.31], [-0.21, -0.075, 0.31]])
THIGH, SHIN = 0.17, 0.17  # segment lengths, m
#: capsule radii (m): hip, knee, foot
LEG_RADII = (0.045, 0.033, 0.027)
#: the knee bends forward on hind legs and backward on fore legs
KNEE_SIGN = np.array([-1.0, -1.0, 1.0, 1.0])

WALK_PHASES = np.array([0.25, 0.75, 0.0, 0.5])  # lateral-sequence walk
TROT_PHASES = np.array([0.5, 1.0, 0.0, 0.5])  # diagonal pairs


def _rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_pitch(p):
    """Rotation that raises the +x axis toward +z by ``p`` radians."""
    c, s = math.cos(p), math.sin(p)
    return np.array([[c, 0.0, -s], [0.0, 1.0, 0.0], [s, 0.0, c]])


def _wrap(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def _smoothstep(x):
    x = min(max(x, 0.0), 1.0)
    return x * x * (3 - 2 * x)


def gait_parameters(speed):
    """Gait at a forward ``speed`` (m/s).

    Returns
    -------
    dict
        ``frequency`` (cycles/s, 0 when standing), ``stride`` (m per cycle),
        ``duty`` (stance fraction of a cycle), ``offsets`` (per-leg phase
        offsets, :data:`LEGS` order), ``lift`` (swing foot height, m),
        ``run`` (0 = walk pattern, 1 = trot pattern).
    """
    v = max(float(speed), 0.0)
    run = _smoothstep((v - 0.6) / 0.5)
    freq = 1.7 * math.sqrt(v / WALK_SPEED) if v > 1e-6 else 0.0
    return {
        "frequency": freq,
        "stride": v / freq if freq > 0 else 0.0,
        "duty": 0.62 - 0.2 * run,
        "offsets": WALK_PHASES + (TROT_PHASES - WALK_PHASES) * run,
        "lift": (0.05 + 0.03 * run) * min(1.0, v / 0.25),
        "run": run,
    }


def dimensions():
    """Size of the creature standing still (m): ``length`` (rump to snout tip,
    tail excluded), ``width`` and ``height`` (ground to ear tips)."""
    xs, ys, zs = [], [], []
    for name, _g, c, a, pitch, _col, _h in PARTS:
        if name == "tail":
            continue
        # axis-aligned extent of a pitched ellipsoid
        M = _rot_pitch(pitch) * np.asarray(a)
        ext = np.sqrt((M ** 2).sum(axis=1))
        xs += [c[0] - ext[0], c[0] + ext[0]]
        ys += [c[1] - ext[1], c[1] + ext[1]]
        zs.append(c[2] + ext[2])
    return {"length": round(max(xs) - min(xs), 4), "width": round(max(ys) - min(ys), 4),
            "height": round(max(zs), 4)}


class Walker:
    """Where the creature goes: a seeded state machine plus smooth turning.

    States last a random time: ``walk`` (1.5-4 s, the first two 1-2 s), ``run``
    (1-2.2 s), ``stop`` (0.7-1.6 s). After a walk comes a stop or a run
    (mostly alternating, a stop first), after either of those a walk. Speed
    follows the state's target with limited acceleration. The turn rate is an
    Ornstein-Uhlenbeck process, overridden by steering:

    * a run is a *dash* across to the other side of the walkable box;
    * every 12-24 s (the first 0.5-1.5 s after the first run; the clock runs
      while no dash or excursion is under way) an *excursion* walks it (for
      at most 6 s, without stopping or running) toward the nearest of the
      left, right and bottom image borders, so that it partly leaves the frame;
    * otherwise, whenever the point 0.6 s ahead leaves the walkable box
      :attr:`INNER` (normalised image coordinates of the ground point, so the
      box follows the view), it steers back toward ``centre``; beyond
      :attr:`OUTER` a run or stop is cut short.

    Parameters
    ----------
    rng : numpy.random.Generator
    fps : float
    to_view : callable
        Ground ``(x, y)`` -> normalised image position ``(u / W, v / H)``.
    from_view : callable
        The inverse of ``to_view``.
    centre : (float, float)
        Ground point to steer back to.
    """

    INNER = (0.2, 0.8, 0.28, 0.84)
    OUTER = (0.1, 0.9, 0.22, 0.9)
    DURATIONS = {"walk": (1.5, 4.0), "run": (1.0, 2.2), "stop": (0.7, 1.6)}
    TARGET_SPEED = {"walk": WALK_SPEED, "run": RUN_SPEED, "stop": 0.0}

    def __init__(self, rng, fps, to_view, from_view, centre):
        self.rng = rng
        self.dt = 1.0 / float(fps)
        self.to_view = to_view
        self.from_view = from_view
        self.centre = np.asarray(centre, float)
        self.x, self.y = self.centre + rng.uniform(-0.3, 0.3, size=2)
        self.heading = float(rng.uniform(-math.pi, math.pi))
        self.speed = WALK_SPEED
        self.omega = 0.0
        self.phase = float(rng.uniform(0, 1))
        self.time = 0.0
        self.mode = "walk"
        self.timer = float(rng.uniform(1.0, 2.0))  # short, so that short clips see more
        self._last_extra = "run"
        # the first run and border visit come early, so that short clips have them
        self._early_walks = 1
        self.excursion_wait = math.inf  # until the first dash is over
        self.goal = None  # [kind, target ground point, seconds left]

    def _here(self):
        return np.array([self.x, self.y])

    def _next_mode(self):
        if self.mode == "walk":
            pick = "run" if self._last_extra == "stop" else "stop"
            if self.rng.random() < 0.25:
                pick = "stop" if pick == "run" else "run"
            self._last_extra = pick
            return pick
        if self.mode == "stop" and self.rng.random() < 0.15:
            return "run"
        return "walk"

    def _set_mode(self, mode):
        rng = self.rng
        if self.mode == "run" and math.isinf(self.excursion_wait):
            self.excursion_wait = float(rng.uniform(0.5, 1.5))
        self.mode = mode
        self.timer = float(rng.uniform(*self.DURATIONS[mode]))
        if mode == "walk" and self._early_walks > 0:
            self._early_walks -= 1
            self.timer = float(rng.uniform(1.0, 2.0))
        if mode == "run":
            # dash across to the far side of the walkable box
            u, _v = self.to_view((self.x, self.y))
            i0, i1, j0, j1 = self.INNER
            tu = (i0 + 0.05 if u > 0.5 else i1 - 0.05) + float(rng.uniform(-0.05, 0.05))
            tv = float(rng.uniform(j0 + 0.1, j1 - 0.1))
            self.goal = ["dash", np.asarray(self.from_view((tu, tv)), float), self.timer]
        elif self.goal is not None and self.goal[0] == "dash":
            self.goal = None

    def _start_excursion(self):
        rng = self.rng
        u, v = self.to_view((self.x, self.y))
        ev = min(max(v, 0.45), 0.8) + float(rng.uniform(-0.05, 0.05))
        eu = min(max(u, 0.3), 0.7) + float(rng.uniform(-0.05, 0.05))
        cands = [np.asarray(self.from_view(p), float) for p in ((0.03, ev), (0.97, ev), (eu, 0.97))]
        best = min(cands, key=lambda c: float(np.hypot(*(c - self._here()))))
        self.goal = ["excursion", best, 6.0]
        if self.mode != "walk":
            self._set_mode("walk")

    def sample(self):
        """Motion state of the current frame (before :meth:`advance`)."""
        g = gait_parameters(self.speed)
        if self.speed < STOP_SPEED:
            state = "stop"
        elif self.speed >= RUN_THRESHOLD:
            state = "run"
        else:
            state = "walk"
        return {"x": self.x, "y": self.y, "heading": _wrap(self.heading), "speed": self.speed,
                "omega": self.omega, "phase": self.phase, "time": self.time, "state": state, "gait": g}

    def advance(self):
        """Move on by one frame, then decide speed and heading for the next.

        Position and phase move with the current frame's speed and heading, so
        a frame's ``speed``/``heading`` are exactly its velocity to the next.
        """
        dt, rng = self.dt, self.rng
        self.x += self.speed * math.cos(self.heading) * dt
        self.y += self.speed * math.sin(self.heading) * dt
        self.phase = (self.phase + gait_parameters(self.speed)["frequency"] * dt) % 1.0
        self.time += dt

        self.timer -= dt
        if self.timer <= 0:
            if self.goal is not None and self.goal[0] == "excursion":
                self.mode = "walk"  # keep walking; stop or run later
                self.timer = float(rng.uniform(0.5, 1.0))
            else:
                self._set_mode(self._next_mode())
        if self.goal is None:
            self.excursion_wait -= dt
            if self.excursion_wait <= 0:
                self._start_excursion()
                self.excursion_wait = float(rng.uniform(12.0, 24.0))

        steer_to, gain = None, 2.5
        if self.goal is not None:
            kind, target_xy, left = self.goal
            self.goal[2] = left - dt
            if left <= 0 or math.hypot(*(target_xy - self._here())) < (0.3 if kind == "dash" else 0.2):
                self.goal = None
                if kind == "dash":
                    self._set_mode("walk")
            else:
                steer_to = target_xy
        if self.goal is None or self.goal[0] == "dash":
            ahead = 0.6 * self.speed
            u, v = self.to_view((self.x + ahead * math.cos(self.heading),
                                 self.y + ahead * math.sin(self.heading)))
            i0, i1, j0, j1 = self.INNER
            o0, o1, p0, p1 = self.OUTER
            if not (o0 <= u <= o1 and p0 <= v <= p1):
                # no running across the border, no parking beyond it
                if self.mode != "walk":
                    self._set_mode("walk")
                steer_to, gain = self.centre, 4.0
            elif steer_to is None and not (i0 <= u <= i1 and j0 <= v <= j1):
                steer_to = self.centre

        target = self.TARGET_SPEED[self.mode]
        self.speed += min(max(target - self.speed, -2.0 * dt), 1.2 * dt)
        self.speed = max(self.speed, 0.0)

        tau, sigma = 1.2, 0.6
        noise = float(rng.standard_normal())
        self.omega += -self.omega / tau * dt + sigma * math.sqrt(dt) * noise
        if steer_to is not None:
            want = math.atan2(steer_to[1] - self.y, steer_to[0] - self.x)
            w_target = gain * _wrap(want - self.heading)
            self.omega += (w_target - self.omega) * min(1.0, 4.0 * dt)
        w_max = min(1.8, 2.0 / max(self.speed, 1e-3))
        self.omega = min(max(self.omega, -w_max), w_max)
        # no turning on the spot: the legs only know how to walk forward
        turn = min(1.0, self.speed / 0.1)
        self.heading += self.omega * turn * dt


# per-part constants for the vectorised pose
_GROUPS = ("body", "head", "tail")
_PART_GROUP = np.array([_GROUPS.index(p[1]) for p in PARTS])
_PART_CENTRE = np.array([p[2] for p in PARTS], float)
#: semi-axis vectors of each part (columns) in body coordinates
_PART_AXES = np.array([_rot_pitch(p[4]) * np.asarray(p[3], float) for p in PARTS])
_PIVOTS = np.array([np.zeros(3), NECK_PIVOT, TAIL_PIVOT])
PART_NAMES = tuple(p[0] for p in PARTS)
PART_COLOURS = tuple(p[5] for p in PARTS)
PART_HIGHLIGHT = np.array([p[6] for p in PARTS])


class FootPlanter:
    """Keeps paws in stance planted on the ground.

    The stateless gait of :func:`pose` keeps a stance paw still only while the
    creature goes straight at constant speed; when it turns or changes speed
    the paw would slide. With a planter a paw is pinned where it touched down
    for its whole stance, and in swing it moves from where it lifted off to
    the gait's touchdown point (same lift arc).
    """

    def __init__(self):
        self.pinned = None  # (4, 2) ground position of each paw at touchdown / lift-off
        self.was_stance = None

    def place(self, paws, stance, swing):
        """Paw centres ``(4, 3)`` given the gait's own ``paws``, ``stance`` and swing progress."""
        if self.pinned is None:
            self.pinned = paws[:, :2].copy()
            self.was_stance = stance.copy()
        touchdown = stance & ~self.was_stance
        self.pinned[touchdown] = paws[touchdown, :2]
        w = (swing * swing * (3 - 2 * swing))[:, None]
        out = paws.copy()
        out[:, :2] = np.where(stance[:, None], self.pinned, (1 - w) * self.pinned + w * paws[:, :2])
        self.was_stance = stance.copy()
        return out


def pose(m, planter=None):
    """World geometry of the creature for one motion sample of :class:`Walker`.

    Pass the same :class:`FootPlanter` for consecutive frames to keep stance
    paws from sliding.

    Returns
    -------
    dict
        ``centres`` (P, 3) and ``axes`` (P, 3, 3) of the ellipsoids of
        :data:`PARTS` (``axes[k]`` holds part ``k``'s semi-axis vectors as
        columns); ``hips``, ``knees``, ``paws`` (4, 3) leg joints in
        :data:`LEGS` order (``paws`` are the paw-sphere centres, one paw radius
        above the ground in stance); ``stance`` (4,) bool, the gait's stance
        phase (paw planted); ``feet`` (4, 3) paw bottoms, i.e. the ground
        contact points when in stance.
    """
    g = m["gait"]
    phase, speed = m["phase"], m["speed"]
    Rw = _rot_z(m["heading"])
    origin = np.array([m["x"], m["y"], 0.0])
    amp = min(1.0, speed / 0.3)
    bob = -(0.008 + 0.012 * g["run"]) * amp * math.cos(4 * math.pi * phase)
    lift = np.array([0.0, 0.0, bob])

    if speed > 0.05:  # the head looks into the turn
        head_yaw = max(-0.35, min(0.35, 0.35 * m["omega"]))
    else:  # ... or looks around
        head_yaw = 0.25 * math.sin(0.9 * m["time"])
    head_nod = 0.05 * amp * math.sin(4 * math.pi * phase)
    if speed < 0.1:
        wag = 0.5 * math.sin(2 * math.pi * 2.0 * m["time"])
    else:
        wag = 0.25 * math.sin(2 * math.pi * phase)
    G = np.stack([np.eye(3), _rot_z(head_yaw) @ _rot_pitch(head_nod), _rot_z(wag)])[_PART_GROUP]
    pv = _PIVOTS[_PART_GROUP]
    c_body = pv + np.einsum("nij,nj->ni", G, _PART_CENTRE - pv) + lift
    centres = origin + c_body @ Rw.T
    axes = np.einsum("ij,njk,nkl->nil", Rw, G, _PART_AXES)

    # feet: in stance fixed on the ground (moving back under the body at the
    # body's speed), in swing brought forward on a lifted arc
    stride, duty, height = g["stride"], g["duty"], g["lift"]
    pl = (phase + g["offsets"]) % 1.0
    stance = pl < duty
    sw = np.clip((pl - duty) / (1 - duty), 0.0, 1.0)
    xr = np.where(stance, stride * (duty / 2 - pl),
                  -stride * duty / 2 + stride * duty * sw * sw * (3 - 2 * sw))
    z = np.where(stance, 0.0, height * np.sin(np.pi * sw))
    r_paw = LEG_RADII[2]
    paw_body = np.stack([HIPS[:, 0] + xr, HIPS[:, 1] * 1.2, r_paw + z], axis=1)
    hips = origin + (HIPS + lift) @ Rw.T
    paws = origin + paw_body @ Rw.T
    if planter is not None:
        paws = planter.place(paws, stance, sw)

    # two-segment leg: the knee lies in the leg's sagittal plane
    d = paws - hips
    dist = np.linalg.norm(d, axis=1)
    dh = d / np.maximum(dist, 1e-9)[:, None]
    L = np.clip(dist, 1e-6, 0.999 * (THIGH + SHIN))
    a = (THIGH ** 2 - SHIN ** 2 + L ** 2) / (2 * L)
    h = np.sqrt(np.maximum(THIGH ** 2 - a ** 2, 0.0))
    fwd = Rw[:, 0]
    n = fwd - (dh @ fwd)[:, None] * dh
    n /= np.maximum(np.linalg.norm(n, axis=1), 1e-9)[:, None]
    knees = hips + dh * a[:, None] + (KNEE_SIGN * h)[:, None] * n
    feet = paws - np.array([0.0, 0.0, r_paw])
    return {"centres": centres, "axes": axes, "hips": hips, "knees": knees, "paws": paws,
            "stance": stance, "feet": feet}

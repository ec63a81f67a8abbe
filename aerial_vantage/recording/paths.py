"""Entity paths and colours of every recording, in one place.

Paths follow the transform tree: everything spatial lives under ``world/`` (3-D, world
frame, z up); the plan view under ``top/`` (the same x, y at z = 0); time series under
``metrics/``; event markers under ``events/``; state lanes under ``states/``; the event
log under ``log``. What the tracker thought lives under ``world/thought/`` (3-D trackers)
and ``world/planar/`` + ``top/planar/`` (planar trackers, chapters 3 and 4).
"""

from __future__ import annotations

WORLD = "world"
CITY = "world/city"
TRACKER = "world/tracker"
TARGET = "world/target"
TRACKER_TRAIL = "world/tracker/trail"
TARGET_TRAIL = "world/target/trail"
TARGET_ESTIMATE = "world/target_estimate"
LINE_OF_SIGHT = "world/line_of_sight"
"""Ground-truth sight line tracker -> target, coloured visible / lost."""
LASER = "world/tracker/laser"
COMMAND = "world/tracker/command"
PLANES = "world/perception/planes"
PLANE_EDGES = "world/perception/obstacle_edges"
MOVERS = "world/perception/movers"
"""The objects the detector tracks besides the target (``LocalScene.movers``): their
velocities as arrows from their track positions, the clearance's moving frames."""

THOUGHT = "world/thought"
DOMINANT_EDGE = "world/thought/dominant_edge"
"""B_e of the dominant plane, drawn thick."""
DANGER_ZONE = "world/thought/danger_zone"
DANGER_PARTS = ("D_N", "D_L", "D_R", "D_V")
"""Sub-entities of DANGER_ZONE, one per region of fig. 5.3."""
V_STAR = "world/thought/v_star"
COMPONENTS = "world/thought/components"
"""Arrows v_r r̂, v_n n̂, v_p p̂ of the dominant plane's action."""
PLANE_ACTIONS = "world/thought/plane_actions"
"""Per-plane actions p_i v_i* (full detail only)."""

PLANAR = "world/planar"
PLANAR_POLYGON = "world/planar/visibility"
PLANAR_GAPS = "world/planar/gaps"
PLANAR_DANGER = "world/planar/danger_zone"
PLANAR_PROB = "world/planar/heading_probability"
PLANAR_STEALTH = "world/planar/stealth"

TOP = "top"
"""Root of the plan view."""
TOP_CITY = "top/city"
TOP_TRACKER = "top/tracker"
TOP_TARGET = "top/target"
TOP_LINE_OF_SIGHT = "top/line_of_sight"
TOP_COMMAND = "top/tracker/command"
TOP_PLANAR = "top/planar"

METRICS = "metrics"
VISIBLE = "metrics/visible"
DETECTED = "metrics/detected"
TRACKER_SPEED = "metrics/speed/tracker"
TARGET_SPEED = "metrics/speed/target"
ALTITUDE = "metrics/altitude/tracker"
TARGET_ALTITUDE = "metrics/altitude/target"
RISK = "metrics/risk"
SDE = "metrics/sde"
N_PLANES = "metrics/planes"
STEP_MS = "metrics/step_ms"
EXPOSED = "metrics/exposed"
"""Ground truth, 0/1: the stealth metric ``exposed`` (deeper than L in the target's view)."""
EXPOSURE_DEPTH = "metrics/exposure_depth"
"""Ground truth: depth (m) of the tracker in the target's true visibility region (planar)."""

EVENTS = "events"
"""Event markers: one entity per kind, ``events/<kind>``."""
STATES = "states"
STATE_VISIBILITY = "states/target"
"""Ground truth: ``visible`` / ``lost``."""
STATE_MODE = "states/tracker_mode"
"""Tracker mode: ``track`` / ``recover`` / ``idle``."""
STATE_STEALTH = "states/stealth"
"""Stealth tracker status (chapter 4), e.g. ``to_lookout``, ``in_lookout``, ``exposed``."""
LOG = "log"

# Colours (RGB), used everywhere for the same thing. Tracker and target match the MuJoCo
# model's rgba (world/builder.py), so recordings and videos agree.
COLOR_TRACKER = (40, 190, 80)
COLOR_TARGET = (50, 100, 240)
COLOR_ESTIMATE = (250, 200, 40)
COLOR_MOVER = (230, 90, 200)
COLOR_BUILDING = (185, 185, 200)
COLOR_WALL = (160, 115, 100)
COLOR_LASER = (230, 230, 230)
COLOR_COMMAND = (255, 140, 0)
COLOR_V_STAR = (255, 255, 255)
COLOR_VISIBLE = (60, 200, 90)
COLOR_LOST = (220, 50, 50)
COLOR_RISK = (230, 80, 60)
COLOR_SDE = (90, 160, 230)

PLANE_COLORS = {0: (190, 110, 255), 1: (40, 220, 220), 2: (255, 110, 160)}
"""Occlusion-plane colour by kind: vertical, horizontal, oblique."""
GAP_COLORS = {0: (190, 110, 255), 1: (255, 170, 40), 2: (160, 160, 160), 3: (120, 120, 120)}
"""Planar gap-edge colour by kind: occlusion (as the occlusion planes), range, FoV, D_min."""
DANGER_COLORS = {
    "D_N": (230, 60, 60, 70),
    "D_L": (240, 130, 40, 70),
    "D_R": (220, 40, 140, 80),
    "D_V": (250, 190, 40, 90),
}
"""Translucent RGBA of the danger-zone regions (fig. 5.3; D_N and D_R in 2-D, fig. 3.7)."""
COMPONENT_COLORS = {"v_r": (255, 200, 0), "v_n": (0, 210, 255), "v_p": (255, 80, 255)}
STEALTH_COLORS = {
    "v_prime": (120, 170, 255),
    "lookout": (60, 220, 140),
    "feasible": (255, 255, 120),
    "stealth_edges": (255, 90, 90),
}
"""V′ (target's visibility), lookout regions S′_g, feasible region 𝓛, stealth edges G′."""
MODE_COLORS = {"track": COLOR_TRACKER, "recover": (250, 160, 30), "idle": (150, 150, 150)}

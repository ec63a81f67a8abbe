"""What the planar trackers (chapters 3 and 4, their baselines) share: input checks, the
planar slice of the scene, and the constraints of section 3.6 applied to a request."""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from aerial_vantage.errors import UserError
from aerial_vantage.numerics import TOL
from aerial_vantage.perception.scene import (
    LocalScene,
    PlanarScene,
)
from aerial_vantage.tracking.base import TrackerOutput
from aerial_vantage.tracking.planar.constraints import STATUS_FREE, constrain_action, fov_cone
from aerial_vantage.tracking.terms import ConstraintReport, TrackerTerms

TWO_PI = 2.0 * math.pi


def require_planar(scene: LocalScene, name: str) -> PlanarScene:
    """``scene.planar``, or ValueError naming the tracker when perception did not make it."""
    if scene.planar is None:
        raise ValueError(
            f"tracker {name!r} needs scene.planar (ask perception for the planar slice)"
        )
    return scene.planar


def constrained_output(
    tracker: Any,
    planar: PlanarScene,
    scene: LocalScene,
    v_request: NDArray,
    yaw_rate: float,
    mode: str,
    terms: TrackerTerms,
    dt: float,
) -> TrackerOutput:
    """Apply the constraints of section 3.6 and package the TrackerOutput (z = 0) with
    ``terms`` and the constraints' report.

    With a limited FoV and a tracked target the request is first kept within
    fov/2 - ``tracker.params.fov_margin`` of the target's bearing (:func:`fov_cone`), then
    the obstacle constraint of eq. 3.24 and the vertex choice of section 3.6.1 apply.
    """
    ctx = tracker.context
    target = np.asarray(scene.target.position, dtype=np.float64)[:2]
    if planar.fov < TWO_PI - TOL.full_turn and scene.target.tracked and np.all(np.isfinite(target)):
        # A rigid sensor with a limited FoV: keep moving within fov/2 - margin of the target.
        d = target - np.asarray(planar.origin, dtype=np.float64)[:2]
        if float(np.linalg.norm(d)) > TOL.length:
            half = max(0.5 * planar.fov - tracker.params.fov_margin, 0.0)
            v_request = fov_cone(v_request, math.atan2(d[1], d[0]), half)
    constrained = constrain_action(
        v_request,
        planar,
        np.nan_to_num(np.asarray(scene.tracker.velocity, dtype=np.float64)[:2]),
        ctx.radius,
        ctx.max_accel,
        ctx.max_speed,
        dt,
        avoid_obstacles=tracker.params.avoid_obstacles,
    )
    v = np.zeros(3)
    v[:2] = constrained.velocity
    report = ConstraintReport(
        np.asarray(v_request, dtype=np.float64),
        () if constrained.status == STATUS_FREE else (constrained.status,),
    )
    return TrackerOutput(
        v, yaw_rate=float(yaw_rate), mode=mode, terms=replace(terms, constraint=report)
    )


def vec2(value: ArrayLike, name: str) -> NDArray[np.float64]:
    v = np.asarray(value, dtype=np.float64).reshape(-1)
    if v.shape[0] < 2:
        raise ValueError(
            f"{name} must have at least 2 components (x, y), got shape {np.shape(value)}"
        )
    return v[:2]


def check_positive(params: Any, names: tuple[str, ...]) -> None:
    """UserError unless every named field of a Params dataclass is a finite number > 0."""
    for key in names:
        value = getattr(params, key)
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
            raise UserError(f"tracker parameter {key!r} must be a positive number, got {value!r}")


def check_non_negative(params: Any, names: tuple[str, ...]) -> None:
    """UserError unless every named field of a Params dataclass is a finite number >= 0."""
    for key in names:
        value = getattr(params, key)
        if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
            raise UserError(f"tracker parameter {key!r} must be a number >= 0, got {value!r}")

"""Synthetic LocalScenes for timing the trackers without perception
(``aerial-vantage bench``, item 3 of :mod:`aerial_vantage.experiment.bench`)."""

from __future__ import annotations

import numpy as np


def synthetic_scene(n_planes: int, rng: np.random.Generator, *, max_range: float = 60.0):
    """A LocalScene with ``n_planes`` well-formed occlusion planes around a tracker at
    (0, 0, 10) and a tracked target 8 m ahead, for timing trackers without perception.

    Each plane has an obstacle edge B_e of 2-10 m at 5-40 m, along z (vertical plane, 60 %),
    horizontal (30 %) or oblique; ``r_hat`` points from the tracker to the foot of the
    perpendicular on the line of B_e, ``p_hat`` along B_e, ``n_hat = r_hat x p_hat`` turned
    to the visible side (the target's, e >= 0); the lateral edges end at ``max_range``.

    Returns
    -------
    LocalScene
        With ``planes`` of length ``n_planes``, obstacle points along the edges, a range
        surface over the upper rows and a detected, tracked target.
    """
    from aerial_vantage.perception.scene import (
        PLANE_HORIZONTAL,
        PLANE_OBLIQUE,
        PLANE_VERTICAL,
        LocalScene,
        OcclusionPlanes,
        RangeSurface,
        TargetEstimate,
        TrackerState,
    )

    if n_planes < 0:
        raise ValueError(f"n_planes must be >= 0, got {n_planes}")
    o = np.array([0.0, 0.0, 10.0])
    x_t = o + np.array([8.0, 0.0, -1.0])
    n = int(n_planes)
    az = rng.uniform(-np.pi, np.pi, n)
    el = np.radians(rng.uniform(-30.0, 20.0, n))
    dist = rng.uniform(5.0, 40.0, n)
    u = np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])
    mid = o + dist[:, None] * u
    kind = rng.choice(
        np.array([PLANE_VERTICAL, PLANE_HORIZONTAL, PLANE_OBLIQUE], np.int8), n, p=[0.6, 0.3, 0.1]
    )
    horizontal = np.column_stack([-np.sin(az), np.cos(az), np.zeros(n)])
    vertical = np.tile([0.0, 0.0, 1.0], (n, 1))
    p_hat = np.where(
        (kind == PLANE_VERTICAL)[:, None],
        vertical,
        np.where((kind == PLANE_HORIZONTAL)[:, None], horizontal, horizontal + vertical),
    )
    p_hat /= np.linalg.norm(p_hat, axis=1, keepdims=True)
    # Foot of the perpendicular from o onto the line of B_e.
    foot = mid + np.einsum("ij,ij->i", o - mid, p_hat)[:, None] * p_hat
    r_hat = (foot - o) / np.linalg.norm(foot - o, axis=1, keepdims=True)
    n_hat = np.cross(r_hat, p_hat)
    n_hat /= np.linalg.norm(n_hat, axis=1, keepdims=True)
    # n_hat points to the visible side: the target's signed distance e must be >= 0.
    n_hat *= np.where(n_hat @ (x_t - o) < 0, -1.0, 1.0)[:, None]
    half = rng.uniform(1.0, 5.0, n)[:, None]
    start, end = mid - half * p_hat, mid + half * p_hat

    def far(p: np.ndarray) -> np.ndarray:
        return o + max_range * (p - o) / np.linalg.norm(p - o, axis=1, keepdims=True)

    planes = OcclusionPlanes(
        origin=o,
        edge_start=start,
        edge_end=end,
        r_hat=r_hat,
        n_hat=n_hat,
        p_hat=p_hat,
        far_start=far(start) if n else np.zeros((0, 3)),
        far_end=far(end) if n else np.zeros((0, 3)),
        kind=kind.astype(np.int8),
        support=rng.integers(5, 50, n).astype(np.int32),
    )
    s = np.linspace(0.0, 1.0, 8)
    points = (start[:, None] + s[None, :, None] * (end - start)[:, None]).reshape(-1, 3)
    mask = np.zeros((91, 360), dtype=bool)
    mask[60:] = True
    sky = rng.normal(size=(200, 3))
    sky[:, 2] = np.abs(sky[:, 2])
    sky /= np.linalg.norm(sky, axis=1, keepdims=True)
    target = TargetEstimate(
        detected=True,
        tracked=True,
        position=x_t.copy(),
        velocity=np.array([1.0, 0.5, 0.0]),
        velocity_sigma=0.2,
        steps_since_seen=0,
        last_seen_position=x_t.copy(),
    )
    return LocalScene(
        tracker=TrackerState(o.copy(), np.zeros(3), heading=0.0, time=0.0),
        planes=planes,
        range_surface=RangeSurface(
            mask=mask, directions=sky, coverage=float(mask.mean()), max_range=max_range
        ),
        obstacle_points=points,
        target=target,
        max_range=max_range,
    )


def moving_target_scenes(scene, steps: int, dt: float) -> list:
    """``steps`` copies of ``scene`` with the target moved along its velocity by one control
    period each: consecutive control steps, so a tracker's warm starts are as near (and as
    far) from the new optimum as in an episode."""
    from dataclasses import replace as _replace

    t = scene.target
    v = np.asarray(t.velocity, dtype=np.float64)
    out = []
    for k in range(steps):
        q = np.asarray(t.position, dtype=np.float64) + k * dt * v
        out.append(_replace(scene, target=_replace(t, position=q, last_seen_position=q.copy())))
    return out

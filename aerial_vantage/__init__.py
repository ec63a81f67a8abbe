"""aerial_vantage: map-free, visibility-based 3-D aerial target tracking in MuJoCo cities.

The package follows one direction of data flow, one stage per sub-package::

    world (TOML -> MjSpec)  ->  sim (MuJoCo state, dynamics, ground truth)
        -> sensing (sweeping laser -> RangeScan)
        -> perception (RangeScan -> LocalScene)
        -> tracking (LocalScene -> velocity command)

with ``experiment`` (episodes, metrics, batches), ``recording`` (rerun) and the CLI around
them. Perception and tracking never import MuJoCo.

The Python API (imported on first use, PEP 562, so that ``import aerial_vantage`` stays
light)::

    from aerial_vantage import load_world, run_episode, make_tracker, TrackerOutput

- worlds: :func:`load_world`, :func:`bundled_worlds`, :class:`WorldConfig`;
- episodes: :func:`run_episode` -> :class:`EpisodeResult` (its :class:`StepRecord` list and
  metrics), :class:`EpisodeStepper` (the same loop one step at a time);
- the stages: :class:`Simulation`, :class:`RangeScan`, :class:`Perception` ->
  :class:`LocalScene` (:class:`TrackerState`), and a tracker (:class:`Tracker` protocol,
  :class:`TrackerOutput` and its :class:`TrackerTerms`, :class:`TrackerContext`,
  :func:`make_tracker`, :func:`available_trackers`, :data:`TRACKERS`);
- batches: :func:`plan_batch`, :func:`run_batch`; suites: :func:`load_suite`,
  :func:`run_suite` -> :class:`SuiteRun` (its rows and paired summary); Gymnasium:
  :class:`AerialVantageEnv` (registered as ``AerialVantage-v0`` and
  ``AerialVantagePlanar-v0``);
- errors: :class:`UserError`, :class:`WorldFileError`.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_EXPORTS = {
    "WorldConfig": "aerial_vantage.config",
    "bundled_worlds": "aerial_vantage.world.world_file",
    "load_world": "aerial_vantage.world.world_file",
    "EpisodeResult": "aerial_vantage.experiment.episode",
    "EpisodeStepper": "aerial_vantage.experiment.episode",
    "run_episode": "aerial_vantage.experiment.episode",
    "StepRecord": "aerial_vantage.experiment.metrics",
    "plan_batch": "aerial_vantage.experiment.batch",
    "run_batch": "aerial_vantage.experiment.batch",
    "load_suite": "aerial_vantage.experiment.suite_parse",
    "run_suite": "aerial_vantage.experiment.suite",
    "SuiteRun": "aerial_vantage.experiment.suite",
    "Simulation": "aerial_vantage.sim",
    "RangeScan": "aerial_vantage.sensing.scan",
    "Perception": "aerial_vantage.perception.pipeline",
    "LocalScene": "aerial_vantage.perception.scene",
    "TrackerState": "aerial_vantage.perception.scene",
    "Tracker": "aerial_vantage.tracking.base",
    "TrackerOutput": "aerial_vantage.tracking.base",
    "TrackerTerms": "aerial_vantage.tracking.terms",
    "TRACKERS": "aerial_vantage.tracking.registry",
    "TrackerContext": "aerial_vantage.tracking.registry",
    "available_trackers": "aerial_vantage.tracking.registry",
    "make_tracker": "aerial_vantage.tracking.registry",
    "AerialVantageEnv": "aerial_vantage.env",
    "UserError": "aerial_vantage.errors",
    "WorldFileError": "aerial_vantage.errors",
}

__all__ = ["__version__", *sorted(_EXPORTS)]


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


def _register_envs() -> None:
    """Register the Gymnasium environments of :mod:`aerial_vantage.env` by name, so that
    ``gymnasium.make("AerialVantage-v0")`` works after ``import aerial_vantage`` (the module
    itself, with MuJoCo, is imported only by ``gymnasium.make``)."""
    from gymnasium.envs.registration import register, registry

    for env_id, entry_point in (
        ("AerialVantage-v0", "aerial_vantage.env:AerialVantageEnv"),
        ("AerialVantagePlanar-v0", "aerial_vantage.env:make_planar"),
    ):
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point)


_register_envs()

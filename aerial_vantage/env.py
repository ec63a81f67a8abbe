"""A Gymnasium environment over the episode loop: the tracker's view in, a velocity out.

Registered as ``AerialVantage-v0`` (3-D, default world ``urban_blocks``) and
``AerialVantagePlanar-v0`` (the planar slice of chapter 3 at the world's ``[planar]``
altitude, default world ``city_blocks_2d``)::

    import gymnasium, aerial_vantage
    env = gymnasium.make("AerialVantage-v0")
    obs, info = env.reset(seed=0, options={"world": "two_buildings"})

Each step is one control period of :class:`~aerial_vantage.experiment.episode.EpisodeStepper`
(the loop :func:`~aerial_vantage.experiment.episode.run_episode` runs too): perceive the
current sweep, fly the action, physics and the next sweep.

Observation (a ``Dict`` space; what a tracker may see, never ground truth):

- ``ranges`` : (h, w) float32, the laser's range image (m), ``max_range`` where nothing was
  hit (and at dropouts);
- ``position``, ``velocity`` : (3,) float64, the tracker's own state (m, m/s);
- ``target_position``, ``target_velocity`` : (3,) float64, perception's target estimate
  (zeros before the target was first seen);
- ``tracked`` : 0 or 1, perception still holds the target (detected, or within its hold).

Action: the commanded velocity (world frame) scaled to the tracker's speed bound V of the
episode's world, in ``Box(-1, 1)``: (3,) in 3-D, (vx, vy) on the planar slice (there the
altitude is held). The command is ``V * action`` (m/s), its norm bounded by V by the
simulation as for every tracker.

Reward, a training signal computed from ground truth like every metric: ``visible`` (1 if the
target is truly in view after the step, else 0) plus ``collision`` (``-collision_penalty`` if
the tracker hit something during the step); both terms are in ``info["reward_terms"]``.
``terminated`` on a collision, ``truncated`` after the episode's steps. ``info["record"]``
holds the step's record (:class:`~aerial_vantage.experiment.metrics.StepRecord` as a dict,
without the machine's timings, NaN as None), and the last step's info the episode's
``metrics``. :attr:`AerialVantageEnv.scene` is the step's full
:class:`~aerial_vantage.perception.scene.LocalScene`, so that the package's own trackers
can act as policies.

``reset(seed=s)`` starts the episode that ``run_episode(world, ..., seed=s)`` would run;
``reset()`` without a seed draws the episode's seed from the environment's generator. With a
suite (``suite="quick", family="corner_hug"`` at construction or in ``reset``'s options) the
seed is the index k of the family's episode, drawn as ``aerial-vantage suite`` draws it (its
world and its own simulation seed; ``info`` names both).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from aerial_vantage.config import WorldConfig
from aerial_vantage.errors import UserError
from aerial_vantage.experiment.episode import EpisodeStepper
from aerial_vantage.perception.scene import LocalScene
from aerial_vantage.records import StepRecord
from aerial_vantage.tracking.base import TrackerOutput
from aerial_vantage.world.world_file import load_world

ENV_ID = "AerialVantage-v0"
PLANAR_ENV_ID = "AerialVantagePlanar-v0"
DEFAULT_WORLD = "urban_blocks"
DEFAULT_PLANAR_WORLD = "city_blocks_2d"
DEFAULT_COLLISION_PENALTY = 10.0
"""Reward lost on a collision (the episode then ends)."""
POLICY_NAME = "policy"
"""The name the records and metrics give the environment's policy."""

POSITION_BOUND = 1e5
"""Bound (m) of the position observations, farther than any world's extent."""
VELOCITY_BOUND = 1e3
"""Bound (m/s) of the velocity observations."""
SEED_BOUND = 2**31
"""``reset()`` without a seed draws the episode's seed below this."""


def suite_world(suite: str, family: str | None, k: int) -> tuple[WorldConfig, int]:
    """Episode ``k`` of ``family`` of the suite ``suite`` (a file or a bundled name; the
    family may be left out in a suite of one): its world and its simulation seed, as
    ``aerial-vantage suite`` draws them
    (:func:`~aerial_vantage.experiment.suite_draw.draw_world`)."""
    from aerial_vantage.experiment.suite_draw import draw_world
    from aerial_vantage.experiment.suite_parse import load_suite

    config = load_suite(suite)
    if family is None:
        if len(config.families) != 1:
            raise UserError(
                f"reset(options=...): suite {config.name!r} has several families; give "
                f"family, one of {', '.join(f.name for f in config.families)}"
            )
        chosen = config.families[0]
    else:
        chosen = config.family(str(family))
    return draw_world(config, chosen, int(k))


def record_info(record: StepRecord) -> dict[str, Any]:
    """A step record as ``info["record"]``: its fields without the timings (they measure the
    machine, not the episode), NaN as None, so that two runs of one seed give equal infos."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(record):
        if f.name.endswith("_ms"):
            continue
        value = getattr(record, f.name)
        if isinstance(value, float) and math.isnan(value):
            value = None
        out[f.name] = value
    return out


class AerialVantageEnv(gym.Env[dict[str, Any], NDArray[np.float64]]):
    """The tracking episode as a Gymnasium environment (see the module docstring).

    Parameters
    ----------
    world : WorldConfig or str
        The world of the episodes (a bundled name or a file); ``reset(options={"world":
        ...})`` changes it (to one with the same laser image).
    suite, family : str, optional
        Draw every episode from this family of this suite instead (the spaces are taken
        from its episode 0).
    planar : bool
        The planar variant: perception builds the planar slice, the action is (vx, vy).
    steps : int, optional
        Control steps of an episode (default: the world's ``steps``).
    dynamics : str
        ``"dynamic"`` or ``"point"`` (see :func:`~aerial_vantage.experiment.run_episode`).
    mobility : str
        ``"point"`` or ``"diffdrive"``.
    collision_penalty : float
        Reward lost on a collision.
    """

    metadata: dict[str, Any] = {"render_modes": []}

    def __init__(
        self,
        world: WorldConfig | str = DEFAULT_WORLD,
        *,
        suite: str | None = None,
        family: str | None = None,
        planar: bool = False,
        steps: int | None = None,
        dynamics: str = "dynamic",
        mobility: str = "point",
        collision_penalty: float = DEFAULT_COLLISION_PENALTY,
    ) -> None:
        self.suite, self.family = suite, family
        if suite is not None:
            world = suite_world(suite, family, 0)[0]
        self.world = load_world(world) if isinstance(world, str) else world
        if planar and self.world.planar is None:
            raise UserError(f"{self.world.source}: the planar environment needs a [planar] table")
        self.planar = planar
        self.steps = steps
        self.dynamics = dynamics
        self.mobility = mobility
        self.collision_penalty = float(collision_penalty)
        self._stepper: EpisodeStepper | None = None
        self._speed = float(self.world.tracker.max_speed)
        """The speed bound V of the running episode's world (the action's scale)."""
        # The spaces are fixed for the environment's life: taken from a first episode.
        probe = self._new_stepper(self.world, 0)
        self._shape = probe.scan.ranges.shape
        self._max_range = float(probe.scan.max_range)
        vector = spaces.Box(-POSITION_BOUND, POSITION_BOUND, shape=(3,), dtype=np.float64)
        speed = spaces.Box(-VELOCITY_BOUND, VELOCITY_BOUND, shape=(3,), dtype=np.float64)
        self.observation_space = spaces.Dict(
            {
                "ranges": spaces.Box(0.0, self._max_range, shape=self._shape, dtype=np.float32),
                "position": vector,
                "velocity": speed,
                "target_position": vector,
                "target_velocity": speed,
                "tracked": spaces.Discrete(2),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, shape=(2 if planar else 3,), dtype=np.float64)

    # ------------------------------------------------------------------ episodes

    def _new_stepper(self, world: WorldConfig, seed: int) -> EpisodeStepper:
        return EpisodeStepper(
            world,
            None,
            steps=self.steps,
            seed=seed,
            dynamics=self.dynamics,
            mobility=self.mobility,
            planar=self.planar,
            name=POLICY_NAME,
        )

    def _episode(
        self, options: dict[str, Any], seed: int
    ) -> tuple[WorldConfig, int, dict[str, Any]]:
        """The episode's world, simulation seed and what ``info`` adds about it."""
        unknown = sorted(set(options) - {"world", "suite", "family"})
        if unknown:
            raise UserError(
                f"reset(options=...): unknown option {unknown[0]!r}; "
                "expected world, suite or family"
            )
        if "world" in options and ("suite" in options or "family" in options):
            raise UserError("reset(options=...): give a world or a suite, not both")
        suite = options.get("suite", None if "world" in options else self.suite)
        if suite is None:
            if "family" in options:
                raise UserError("reset(options=...): family is a family of a suite; give a suite")
            world = options.get("world", self.world)
            return (load_world(world) if isinstance(world, str) else world), seed, {}
        family = options.get("family", None if "suite" in options else self.family)
        world, sim_seed = suite_world(str(suite), family, seed)
        return world, sim_seed, {"episode": seed}

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start an episode: ``seed`` is the episode's seed (as in ``run_episode``); options
        ``world`` (a WorldConfig, bundled name or file), or ``suite`` and ``family``."""
        super().reset(seed=seed)
        episode_seed = int(seed) if seed is not None else int(self.np_random.integers(SEED_BOUND))
        world, sim_seed, extra = self._episode(dict(options or {}), episode_seed)
        if self.planar and world.planar is None:
            raise UserError(
                f"reset(options=...): world {world.name!r} has no [planar] table, which the "
                "planar environment needs"
            )
        stepper = self._new_stepper(world, sim_seed)
        if stepper.scan.ranges.shape != self._shape:
            raise UserError(
                f"reset(options=...): world {world.name!r} has a laser image of shape "
                f"{stepper.scan.ranges.shape}, this environment's is {self._shape}; "
                "make a new environment for it"
            )
        self._stepper = stepper
        self._speed = float(world.tracker.max_speed)
        scene = stepper.perceive()
        return self._observation(scene), {"world": world.name, "seed": sim_seed, **extra}

    def step(
        self, action: NDArray[np.float64]
    ) -> tuple[dict[str, Any], float, bool, bool, dict[str, Any]]:
        """Fly ``action`` for one control period."""
        stepper = self._stepper
        if stepper is None or stepper.scene is None:
            raise RuntimeError("AerialVantageEnv.step: call reset() first (or again)")
        a = self._speed * np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        velocity = np.array([a[0], a[1], 0.0]) if self.planar else a
        record = stepper.advance(TrackerOutput(velocity, mode=POLICY_NAME))
        terms = {
            "visible": 1.0 if stepper.sim.target_visible() else 0.0,
            "collision": -self.collision_penalty if record.collision else 0.0,
        }
        reward = terms["visible"] + terms["collision"]
        terminated = bool(record.collision)
        truncated = stepper.done and not terminated
        info: dict[str, Any] = {"record": record_info(record), "reward_terms": terms}
        scene = stepper.perceive()
        if terminated or truncated:
            info["metrics"] = stepper.result().metrics
            stepper.scene = None  # the episode is over: step() needs a reset()
        return self._observation(scene), reward, terminated, truncated, info

    # ------------------------------------------------------------------ views

    @property
    def scene(self) -> LocalScene | None:
        """The current step's LocalScene (the tracker's full view; None after the end)."""
        return None if self._stepper is None else self._stepper.scene

    @property
    def stepper(self) -> EpisodeStepper | None:
        """The running episode (its records, its ``result()``)."""
        return self._stepper

    def _observation(self, scene: LocalScene) -> dict[str, Any]:
        assert self._stepper is not None
        ranges = self._stepper.scan.ranges
        image = np.where(np.isfinite(ranges), ranges, self._max_range).astype(np.float32)
        target = scene.target
        seen = bool(np.all(np.isfinite(target.position)))
        return {
            "ranges": image,
            "position": np.array(scene.tracker.position, dtype=np.float64),
            "velocity": np.array(scene.tracker.velocity, dtype=np.float64),
            "target_position": np.array(target.position if seen else np.zeros(3)),
            "target_velocity": np.array(target.velocity, dtype=np.float64),
            "tracked": int(target.tracked),
        }


def make_planar(world: WorldConfig | str = DEFAULT_PLANAR_WORLD, **kwargs: Any) -> AerialVantageEnv:
    """The planar environment (``AerialVantagePlanar-v0``)."""
    return AerialVantageEnv(world, planar=True, **kwargs)

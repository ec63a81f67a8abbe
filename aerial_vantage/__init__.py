"""aerial_vantage: map-free, visibility-based 3-D aerial target tracking in MuJoCo cities.

The package follows one direction of data flow, one stage per sub-package::

    world (TOML -> MjSpec)  ->  sim (MuJoCo state, dynamics, ground truth)
        -> sensing (sweeping laser -> RangeScan)
        -> perception (RangeScan -> LocalScene)
        -> tracking (LocalScene -> velocity command)

with ``experiment`` (episodes, metrics, batches), ``recording`` (rerun) and the CLI around
them. Perception and tracking never import MuJoCo.
"""

__version__ = "0.1.0"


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

"""The Gymnasium environment: the API checker, and the episode it runs is run_episode's."""

from __future__ import annotations

import gymnasium
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import aerial_vantage  # noqa: F401 - registers the environments
from aerial_vantage.env import AerialVantageEnv
from aerial_vantage.errors import UserError
from aerial_vantage.experiment import run_episode
from aerial_vantage.experiment.episode import tracker_context
from aerial_vantage.tracking import make_tracker


@pytest.mark.parametrize(
    ("env_id", "world"), [("AerialVantage-v0", "single_wall"), ("AerialVantagePlanar-v0", "maze")]
)
def test_check_env_passes(env_id, world):
    env = gymnasium.make(env_id, world=world, steps=4)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


def test_defaults_and_spaces():
    env = gymnasium.make("AerialVantage-v0").unwrapped
    obs, info = env.reset(seed=0)
    assert info == {"world": "urban_blocks", "seed": 0}
    assert obs["ranges"].dtype == np.float32
    assert obs["ranges"].shape == env.stepper.scan.ranges.shape
    assert env.action_space.shape == (3,)
    planar = gymnasium.make("AerialVantagePlanar-v0").unwrapped
    assert planar.action_space.shape == (2,) and planar.world.name == "city_blocks_2d"


def _vantage_through_env(world: str, tracker: str, steps: int, seed: int, planar: bool):
    env = AerialVantageEnv(world, planar=planar, steps=steps)
    w = env.world
    env.reset(seed=seed)
    laser = env.stepper.sim.laser_config
    policy = make_tracker(tracker, tracker_context(w, laser), w.tracker.params)
    policy.reset()
    rewards, infos, done = [], [], False
    while not done:
        output = policy.act(env.scene, w.dt)
        action = np.asarray(output.velocity) / w.tracker.max_speed
        _, reward, terminated, truncated, info = env.step(action[:2] if planar else action)
        rewards.append(reward)
        infos.append(info)
        done = terminated or truncated
    return env, rewards, infos


@pytest.mark.parametrize(
    ("world", "tracker", "planar"),
    [("two_buildings", "vantage", False), ("city_blocks_2d", "vantage2d", True)],
)
def test_the_vantage_tracker_as_policy_flies_run_episodes_trajectory(world, tracker, planar):
    steps, seed = 12, 3
    env, rewards, infos = _vantage_through_env(world, tracker, steps, seed, planar)
    ref = run_episode(world, tracker, steps=steps, seed=seed)
    got = env.stepper.result()
    assert len(got.records) == len(ref.records) == steps
    # The action is the velocity over V, and V * (v / V) may differ from v by an ulp.
    for name in ("tracker_pos", "tracker_vel", "target_pos", "command"):
        np.testing.assert_allclose(got.array(name), ref.array(name), rtol=0, atol=1e-9)
    for name in ("visible", "detected", "tracked", "n_planes", "collision"):
        np.testing.assert_array_equal(got.array(name), ref.array(name))
    # The reward is the ground-truth visibility after each step, minus collisions.
    after = list(ref.array("visible")[1:]) + [env.stepper.sim.target_visible()]
    assert rewards == [float(v) for v in after]
    for info, reward in zip(infos, rewards, strict=True):
        assert sum(info["reward_terms"].values()) == reward
    assert infos[-1]["metrics"]["visible_steps"] == ref.metrics["visible_steps"]
    assert "metrics" not in infos[0]


def test_a_collision_ends_the_episode_with_the_penalty():
    env = AerialVantageEnv("single_wall", steps=200, collision_penalty=5.0)
    env.reset(seed=0)
    wall = env.world.walls[0]
    middle = (np.array(wall.start) + np.array(wall.end)) / 2
    toward = np.array([*middle, 0.0]) - env.stepper.sim.body_position("tracker")
    toward[2] = 0.0
    action = toward / np.linalg.norm(toward)
    for _ in range(200):
        _, reward, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert info["reward_terms"]["collision"] == -5.0 and info["record"]["collision"]
    assert info["metrics"]["collisions"] == 1
    with pytest.raises(RuntimeError, match="reset"):
        env.step(action)


def test_reset_options_world_and_errors(tmp_path):
    env = AerialVantageEnv("single_wall", steps=3)
    _, info = env.reset(seed=1, options={"world": "two_buildings"})
    assert info["world"] == "two_buildings"
    with pytest.raises(UserError, match="unknown option 'wrld'"):
        env.reset(options={"wrld": "two_buildings"})
    with pytest.raises(UserError, match="laser image of shape"):
        env.reset(options={"world": "maze"})
    with pytest.raises(UserError, match="give a suite"):
        env.reset(options={"family": "dense"})
    with pytest.raises(UserError, match="no \\[planar\\] table"):
        AerialVantageEnv("maze", planar=True, steps=3).reset(options={"world": "two_buildings"})


def test_suite_episodes_are_the_suites_draws():
    from aerial_vantage.experiment.suite_draw import draw_world
    from aerial_vantage.experiment.suite_parse import load_suite

    env = AerialVantageEnv(suite="quick", family="corner_hug", steps=3)
    obs, info = env.reset(seed=2)
    suite = load_suite("quick")
    world, sim_seed = draw_world(suite, suite.family("corner_hug"), 2)
    assert info == {"world": world.name, "seed": sim_seed, "episode": 2}
    np.testing.assert_allclose(obs["position"], world.tracker.start)
    assert env.stepper.world == world
    # the speed bound of the drawn world scales the action
    env.step(np.array([1.0, 0.0, 0.0]))
    assert env.stepper.records[0].command[0] == world.tracker.max_speed
    _, info = env.reset(seed=0, options={"world": "single_wall"})
    assert info == {"world": "single_wall", "seed": 0}
    with pytest.raises(UserError, match="no family 'nope'"):
        env.reset(options={"suite": "quick", "family": "nope"})
    with pytest.raises(UserError, match="several families"):
        env.reset(options={"suite": "quick"})

"""The Gymnasium environment: the checker passes, episodes are seeded, rewards follow Table I."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sim
from sim.env import ENV_ID, REWARDS, UsarEnv, make_env


@pytest.mark.parametrize("name", ["A", "B", "C"])
def test_env_checker_passes_on_every_shipped_scene(name: str):
    check_env(gym.make(ENV_ID, scene=name, render_mode="rgb_array").unwrapped)


def test_same_seed_same_episode():
    def run(seed: int) -> list[float]:
        env = make_env("A", max_steps=200)
        env.reset(seed=seed)
        env.action_space.seed(seed)
        rewards = []
        for _ in range(200):
            obs, reward, terminated, truncated, _ = env.step(env.action_space.sample())
            rewards.append(reward)
            if terminated or truncated:
                break
        rewards.append(float(obs["thermal"].sum()))
        return rewards

    assert run(3) == run(3)
    assert run(3) != run(4)


def test_rewards_and_termination():
    scene = sim.parse_scene("# scene: e\n# start: 0 1 N\n#.\n..\n")
    env = UsarEnv(scene)
    env.reset(seed=0)
    # Facing north at (0, 1): rubble ahead.
    assert env.step(0)[1] == REWARDS["collision"]
    assert env.step(3)[1] == REWARDS["turn"]  # now east
    obs, reward, terminated, _, info = env.step(0)  # into (1, 1), new
    assert reward == REWARDS["new_cell"] and not terminated
    assert list(obs["pose"]) == [1, 1, 1]
    env.step(2)  # face north
    obs, reward, terminated, _, info = env.step(0)  # into (1, 0): the last reachable cell
    assert reward == REWARDS["new_cell"] and terminated
    assert info["visited"] == info["reachable"] == 3


def test_falling_ends_the_episode():
    env = UsarEnv(sim.parse_scene("# scene: f\n# start: 0 1 N\nD.\n..\n"))
    env.reset(seed=0)
    _, reward, terminated, _, info = env.step(0)
    assert terminated and reward == REWARDS["fell"] and info["outcome"] == "fell"


def test_time_limit_is_a_wrapper():
    env = make_env("B", max_steps=5)
    env.reset(seed=1)
    for _ in range(4):
        assert not env.step(2)[3]
    assert env.step(2)[3]  # truncated at the fifth step


def test_render_is_the_front_camera():
    env = UsarEnv("A", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert isinstance(frame, np.ndarray) and frame.shape == (120, 160, 3)


def test_bad_action_is_refused():
    env = UsarEnv("A")
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not one of 0, 1, 2, 3"):
        env.step(7)


def test_the_environment_rewards_what_the_learners_reward() -> None:
    """The Gymnasium environment and the console's learners agree where they reward the
    same event (they once disagreed on a slip: −1 here, −2 there)."""
    from server.deliberation.rewards import Rewards

    learners = Rewards()
    assert REWARDS["collision"] == learners.collision
    assert REWARDS["stuck"] == learners.stuck
    assert REWARDS["fell"] == learners.fell
    assert REWARDS["new_cell"] == learners.move_new_desired
    assert REWARDS["visited_cell"] == learners.move_visited

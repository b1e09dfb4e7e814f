"""The Gymnasium environment: Gymnasium's own checker, the expert driving
a route to its goal, seeded episodes that repeat exactly, and bad
arguments that raise clear Python exceptions."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import samdrive


def test_passes_gymnasiums_env_checker():
    env = samdrive.DrivingEnv(town="Town01", task="regular")
    check_env(env, skip_render_check=True)


def test_registered_ids_make_envs():
    env = gym.make("samdrive/NoCrash-Dense-Town02-v0", camera=False)
    obs, info = env.reset(seed=0, options={"route": 0})
    assert "rgb" not in obs and info["route_m"] > 0


def test_the_expert_drives_a_short_route_to_its_goal():
    env = gym.make("samdrive/NoCrash-Town01-v0")
    obs, info = env.reset(seed=1, options={"route": 3})
    assert obs["rgb"].shape == (88, 200, 3) and obs["segmentation"].max() <= 5
    policy = samdrive.expert_policy(env)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        steps += 1
        if terminated or truncated:
            break
    assert info["end"] == "success", info
    assert terminated and not truncated
    assert info["counts"]["red_lights"] == 0
    # The reward is the route made good: about its length.
    assert abs(total - info["progress_m"]) < 1e-6
    assert 100 < steps < 1319


def test_a_seeded_episode_repeats_frame_for_frame():
    def run():
        env = samdrive.DrivingEnv(town="Town01", task="regular")
        obs, _ = env.reset(seed=7)
        frames = [obs]
        rng = np.random.default_rng(3)
        for _ in range(30):
            obs, *_ = env.step(rng.uniform([-0.3, 0.3, 0.0], [0.3, 0.8, 0.1]).astype(np.float32))
            frames.append(obs)
        return frames

    a, b = run(), run()
    for fa, fb in zip(a, b):
        for k in fa:
            assert np.array_equal(fa[k], fb[k]), k


def test_bad_arguments_raise_clear_exceptions():
    env = samdrive.DrivingEnv()
    with pytest.raises(ValueError, match="Town99"):
        env.reset(options={"town": "Town99"})
    with pytest.raises(ValueError, match="spawn points"):
        env.reset(options={"start": 9999, "goal": 1})
    with pytest.raises(ValueError, match="unknown reset options"):
        env.reset(options={"wheather": 3})
    with pytest.raises(ValueError, match="route 99"):
        env.reset(options={"route": 99})
    with pytest.raises(ValueError):
        env.reset(options={"weather": 99})
    with pytest.raises(RuntimeError, match="reset"):
        samdrive.DrivingEnv().step([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="render_mode"):
        samdrive.DrivingEnv(render_mode="human")


def test_the_native_vector_env_steps_each_env_as_it_steps_alone():
    n, steps = 2, 25
    rng = np.random.default_rng(5)
    actions = rng.uniform([-0.2, 0.3, 0.0], [0.2, 0.9, 0.05], size=(steps, n, 3)).astype(np.float32)
    vec = samdrive.VecDrivingEnv(n, town="Town01", task="regular")
    assert vec.observation_space["rgb"].shape == (n, 88, 200, 3)
    obs, _ = vec.reset(seed=11)
    batched = [obs]
    for t in range(steps):
        obs, reward, term, trunc, info = vec.step(actions[t])
        assert reward.shape == (n,) and term.dtype == bool
        batched.append(obs)
    for i in range(n):
        env = samdrive.DrivingEnv(town="Town01", task="regular")
        o, _ = env.reset(seed=11 + i)
        alone = [o]
        for t in range(steps):
            o, *_ = env.step(actions[t, i])
            alone.append(o)
        for t in range(steps + 1):
            for k in alone[t]:
                assert np.array_equal(np.asarray(batched[t][k])[i], alone[t][k]), (i, t, k)
    with pytest.raises(ValueError, match="num_envs"):
        samdrive.VecDrivingEnv(0)

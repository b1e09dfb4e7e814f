"""Several DrivingEnvs stepped at once in Rust threads.

``VecDrivingEnv(n, **kwargs)`` is a Gymnasium ``VectorEnv`` of ``n``
``DrivingEnv(**kwargs)``: each step hands all ``n`` actions to the native
``step_many``, which steps every world and renders every camera on its own
thread with the GIL released, then builds the batched observations. Each
sub-environment owns its world and camera, so its frames are exactly those
it gives alone (tested). Episodes reset on the step after they end
(Gymnasium's ``NEXT_STEP`` autoreset); ``reset(seed=s)`` seeds
sub-environment ``i`` with ``s + i``.
"""

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space, concatenate, create_empty_array

from . import _native
from .env import DrivingEnv


class VecDrivingEnv(VectorEnv):
    """``num_envs`` DrivingEnvs (same keyword arguments) in lockstep."""

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(self, num_envs, **kwargs):
        if int(num_envs) < 1:
            raise ValueError(f"num_envs {num_envs}: at least 1")
        self.num_envs = int(num_envs)
        self.envs = [DrivingEnv(**kwargs) for _ in range(self.num_envs)]
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._autoreset = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed=None, options=None):
        if seed is None:
            seeds = [None] * self.num_envs
        elif isinstance(seed, int):
            seeds = [seed + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
        obs, infos = [], {}
        for i, env in enumerate(self.envs):
            o, info = env.reset(seed=seeds[i], options=options)
            obs.append(o)
            infos = self._add_info(infos, info, i)
        self._autoreset[:] = False
        return self._batch(obs), infos

    def step(self, actions):
        actions = np.asarray(actions, dtype=np.float64).reshape(self.num_envs, 3)
        live = [i for i in range(self.num_envs) if not self._autoreset[i]]
        results = _native.step_many(
            [self.envs[i]._sim for i in live],
            [self.envs[i]._action(actions[i]) for i in live],
        )
        end_of = {i: end for i, (end, _) in zip(live, results)}
        failed = [(i, err) for i, (_, err) in zip(live, results) if err is not None]
        obs, infos = [], {}
        rewards = np.zeros(self.num_envs)
        terminated = np.zeros(self.num_envs, dtype=bool)
        truncated = np.zeros(self.num_envs, dtype=bool)
        bad = dict(failed)
        for i, env in enumerate(self.envs):
            if i in bad:
                continue
            if self._autoreset[i]:
                o, info = env.reset()
            else:
                o, rewards[i], terminated[i], truncated[i], info = env._after_step(end_of[i])
            obs.append(o)
            infos = self._add_info(infos, info, i)
        self._autoreset = terminated | truncated
        if bad:
            # The others' steps are kept (their state and autoreset flags are
            # current); the failed ones are where they were.
            i, err = failed[0]
            raise RuntimeError(f"sub-environment {i}: {err}")
        return self._batch(obs), rewards, terminated, truncated, infos

    def _batch(self, obs):
        """The sub-environments' observations in fresh batched arrays (a
        caller may keep them: the next step does not overwrite them)."""
        out = create_empty_array(self.single_observation_space, self.num_envs)
        return concatenate(self.single_observation_space, obs, out)

    def close_extras(self, **kwargs):
        for env in self.envs:
            env.close()

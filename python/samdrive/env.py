"""A Gymnasium environment over samdrive's simulator (``samdrive._native``).

One episode is one NoCrash-style route: the car starts at a spawn point,
follows the planner's commands to a goal, and the benchmark's judge decides
each frame whether the episode has ended — ``terminated`` on arrival or on
a collision (NoCrash ends episodes at the first collision), ``truncated``
at the timeout — all by the rules of `suites/nocrash.ron`. Frames are 0.1 s.
"""

import json

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from . import _native

H, W = 88, 200
# CARLA's command codes, in observation order: follow, left, right,
# straight, goal.
COMMANDS = (2, 3, 4, 5, 0)


def default_reward(before, after):
    """Metres of route made good this frame, minus 10 per new red-light
    crossing, 5 per new opposite-lane or off-road infraction, and 100 for
    a collision that ends the episode. Replace it with ``reward_fn``."""
    c0, c1 = before["counts"], after["counts"]
    r = after["progress_m"] - before["progress_m"]
    r -= 10.0 * (c1["red_lights"] - c0["red_lights"])
    r -= 5.0 * (c1["otherlane"] - c0["otherlane"] + c1["offroad"] - c0["offroad"])
    if after.get("end", "").startswith("collision"):
        r -= 100.0
    return float(r)


class DrivingEnv(gym.Env):
    """Drive a route of a town with the camera (RGB + 6-class
    segmentation, 88 x 200), speed, command and stop intentions.

    Parameters: ``town`` (Town01, Town02 or a town file), ``weather``
    (CARLA id 1..14), ``task`` (NoCrash traffic: empty, regular, dense) or
    ``vehicles``/``pedestrians``, ``privileged`` (adds the ego's pose),
    ``camera`` (False: no images, faster), ``reward_fn(before, after)``.
    ``reset(seed, options)`` takes ``route`` (index into the town's NoCrash
    pose list), or ``start`` and ``goal`` spawn points, and any of the
    parameters above for that episode; without a route it draws one of the
    town's NoCrash pairs from the env's seeded generator.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, town="Town01", weather=1, task="empty", vehicles=None,
                 pedestrians=None, privileged=False, camera=True, reward_fn=None,
                 render_mode=None):
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode {render_mode!r}: only 'rgb_array'")
        if render_mode == "rgb_array" and not camera:
            raise ValueError("render_mode 'rgb_array' needs camera=True")
        self.render_mode = render_mode
        self._sim = _native.Simulator(camera=camera)
        self._camera = camera
        self._defaults = dict(town=town, weather=weather, task=task,
                              vehicles=vehicles, pedestrians=pedestrians)
        self._privileged = privileged
        self._reward = reward_fn or default_reward
        self._last = None
        self._pose_cache = {}
        obs = {
            "speed": spaces.Box(0.0, 50.0, (1,), np.float32),
            "command": spaces.Discrete(len(COMMANDS)),
            "intentions": spaces.Box(0.0, 1.0, (3,), np.float32),
        }
        if camera:
            obs["rgb"] = spaces.Box(0, 255, (H, W, 3), np.uint8)
            obs["segmentation"] = spaces.Box(0, 5, (H, W), np.uint8)
        if privileged:
            obs["pose"] = spaces.Box(-np.inf, np.inf, (3,), np.float64)
        self.observation_space = spaces.Dict(obs)
        self.action_space = spaces.Box(
            np.array([-1.0, 0.0, 0.0], np.float32),
            np.array([1.0, 1.0, 1.0], np.float32),
        )

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        o = dict(self._defaults)
        o.update(options or {})
        unknown = set(o) - {"town", "weather", "task", "vehicles", "pedestrians",
                            "route", "start", "goal", "seed"}
        if unknown:
            raise ValueError(f"unknown reset options: {sorted(unknown)}")
        town, task = o["town"], str(o["task"]).lower()
        if ("start" in o) != ("goal" in o):
            raise ValueError("give both 'start' and 'goal', or a 'route'")
        if "start" in o:
            start, goal = int(o["start"]), int(o["goal"])
        else:
            pairs = self._routes(town)
            k = o.get("route")
            if k is None:
                k = int(self.np_random.integers(len(pairs)))
            if not 0 <= int(k) < len(pairs):
                raise ValueError(f"route {k}: {town} has NoCrash routes 0..{len(pairs) - 1}")
            start, goal = pairs[int(k)]
        if o["vehicles"] is None or o["pedestrians"] is None:
            # NoCrash's traffic for the task in this town (suites/nocrash.ron).
            traffic = _native.traffic("nocrash", town, task)
        vehicles = traffic[0] if o["vehicles"] is None else int(o["vehicles"])
        pedestrians = traffic[1] if o["pedestrians"] is None else int(o["pedestrians"])
        world_seed = o.get("seed")
        if world_seed is None:
            world_seed = int(self.np_random.integers(2**63 - 1))
        self._sim.reset(town, int(o["weather"]), start, goal, vehicles, pedestrians,
                        int(world_seed))
        raw = self._raw()
        self._last = raw
        return self._obs(raw), self._info(raw)

    def _routes(self, town):
        """The town's NoCrash (start, goal) pairs, read from the suite file
        once per town."""
        if town not in self._pose_cache:
            self._pose_cache[town] = _native.poses("nocrash", town, "navigation")
        return self._pose_cache[town]

    def step(self, action):
        a = self._action(action)
        return self._after_step(self._sim.step(*a))

    def _action(self, action):
        """The action as three floats (after checking an episode runs)."""
        if self._last is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(3)
        return float(a[0]), float(a[1]), float(a[2])

    def _after_step(self, end):
        """Observation, reward, flags and info once the simulator stepped
        (here or, for several envs at once, in ``samdrive.VecDrivingEnv``)."""
        raw = self._raw()
        if end is not None:
            raw["end"] = end
        reward = self._reward(self._last, raw)
        self._last = raw
        terminated = end is not None and end != "timeout"
        truncated = end == "timeout"
        return self._obs(raw), reward, terminated, truncated, self._info(raw)

    def render(self):
        if self.render_mode == "rgb_array" and self._last is not None:
            return self._image(self._last["rgb"], 3)
        return None

    def expert_action(self):
        """The rule-based expert's action for the frame now (privileged)."""
        return np.array(self._sim.expert(), dtype=np.float32)

    def _raw(self):
        raw = dict(self._sim.observe())
        raw["counts"] = json.loads(raw["counts"])
        return raw

    @staticmethod
    def _image(data, channels):
        a = np.frombuffer(data, dtype=np.uint8)
        return a.reshape((H, W, channels) if channels > 1 else (H, W))

    def _obs(self, raw):
        obs = {
            "speed": np.array([raw["speed"]], dtype=np.float32),
            "command": COMMANDS.index(raw["command"]),
            "intentions": np.array(raw["intentions"], dtype=np.float32),
        }
        if self._camera:
            obs["rgb"] = self._image(raw["rgb"], 3)
            obs["segmentation"] = self._image(raw["segmentation"], 1)
        if self._privileged:
            obs["pose"] = np.array([raw["x"], raw["y"], raw["yaw"]], dtype=np.float64)
        return obs

    @staticmethod
    def _info(raw):
        keys = ("time_s", "progress_m", "route_m", "timeout_s", "driven_m", "counts", "end")
        return {k: raw[k] for k in keys if k in raw}


def expert_policy(env):
    """The expert as a policy: ``action = expert_policy(env)(obs)`` drives
    ``env`` (a DrivingEnv, or a wrapper of one) as the collector does."""
    base = env.unwrapped

    def act(_obs):
        return base.expert_action()

    return act

"""samdrive for Python: the SAM paper's driving world without CARLA.

- ``samdrive.DrivingEnv``: a Gymnasium environment (RGB and segmentation
  camera, speed, command, stop intentions; NoCrash's judge), registered as
  ``samdrive/NoCrash-Town01-v0`` and ``samdrive/NoCrash-Town02-v0``.
- ``samdrive.VecDrivingEnv``: several of them stepped at once in Rust
  threads (a Gymnasium ``VectorEnv``).
- ``samdrive.Dataset``: the collector's episode files (``sim collect``) as
  numpy arrays, with a ``torch.utils.data.Dataset`` adapter.
- ``samdrive.expert_policy``: the rule-based expert, as a policy of an env.
- ``samdrive.bench``: the benchmarks (NoCrash, Traffic-light,
  Traffic-school, CoRL2017) for any Python policy, with ``bench``'s judge,
  results files and tables (``samdrive.bench.run(policy)``).
"""

from .env import DrivingEnv, expert_policy
from .dataset import Dataset
from .vector import VecDrivingEnv
from . import bench

__all__ = ["DrivingEnv", "VecDrivingEnv", "Dataset", "expert_policy", "bench"]


def _register():
    import gymnasium

    for town in ("Town01", "Town02"):
        for task in ("Empty", "Regular", "Dense"):
            suffix = "" if task == "Empty" else f"{task}-"
            env_id = f"samdrive/NoCrash-{suffix}{town}-v0"
            if env_id not in gymnasium.registry:
                gymnasium.register(
                    id=env_id,
                    entry_point="samdrive.env:DrivingEnv",
                    kwargs={"town": town, "task": task.lower()},
                )


_register()

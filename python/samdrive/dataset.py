"""The collector's episode files (``sim collect``) as numpy arrays.

``Dataset(dir)[i]`` is frame ``i`` of the collection in episode order: a
dict with ``rgb`` (88 x 200 x 3 uint8), ``segmentation`` (88 x 200 uint8),
``speed`` (m/s), ``command`` (CARLA's code), ``intentions`` (3 floats) and
the expert's label ``controls`` (steer, throttle, brake). ``torch()``
gives a ``torch.utils.data.Dataset`` of the same frames as tensors.
"""

import bisect
import collections
import json
import os

import numpy as np

from . import _native

H, W = 88, 200


# Episode files kept open at once per process (the rest are reopened when
# needed), so a large collection does not run out of file descriptors.
OPEN_FILES = 16


class Dataset:
    """Random access to every frame of a collection directory.

    Files are opened lazily and per process: a ``torch`` DataLoader's
    workers (forked or spawned) each open their own, so no two processes
    share a file position, and the object pickles without them."""

    def __init__(self, directory):
        self.directory = str(directory)
        paths = _native.episode_files(self.directory)
        if not paths:
            raise FileNotFoundError(f"{self.directory}: no episode files (sim collect writes them)")
        self._paths = [str(p) for p in paths]
        self._files = collections.OrderedDict()
        self._pid = os.getpid()
        self._starts = []
        n = 0
        for p in self._paths:
            self._starts.append(n)
            n += len(_native.EpisodeFile(p))
        self._len = n

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_files"] = collections.OrderedDict()
        return state

    def _file(self, path):
        if self._pid != os.getpid():
            self._files = collections.OrderedDict()
            self._pid = os.getpid()
        f = self._files.get(path)
        if f is None:
            f = _native.EpisodeFile(path)
            self._files[path] = f
            while len(self._files) > OPEN_FILES:
                self._files.popitem(last=False)
        else:
            self._files.move_to_end(path)
        return f

    def __len__(self):
        return self._len

    def spans(self):
        """(episode file, index of its first frame, its frame count), in
        order: where each episode's frames lie in the collection."""
        ends = self._starts[1:] + [self._len]
        return [(p, a, b - a) for p, a, b in zip(self._paths, self._starts, ends)]

    def episodes(self):
        """The episode files, in order, with their settings."""
        return [(p, json.loads(self._file(p).meta())) for p in self._paths]

    def __getitem__(self, i):
        if not isinstance(i, (int, np.integer)):
            raise TypeError(f"frame index {i!r}: an integer")
        if i < 0:
            i += self._len
        if not 0 <= i < self._len:
            raise IndexError(f"frame {i} of {self._len}")
        e = bisect.bisect_right(self._starts, i) - 1
        raw = self._file(self._paths[e]).frame(int(i - self._starts[e]))
        return {
            "rgb": np.frombuffer(raw["rgb"], dtype=np.uint8).reshape(H, W, 3),
            "segmentation": np.frombuffer(raw["segmentation"], dtype=np.uint8).reshape(H, W),
            "speed": np.float32(raw["speed"]),
            "command": int(raw["command"]),
            "intentions": np.array(raw["intentions"], dtype=np.float32),
            "controls": np.array([raw["steer"], raw["throttle"], raw["brake"]], dtype=np.float32),
        }

    def torch(self):
        """The frames as a ``torch.utils.data.Dataset`` of tensors (needs
        torch): RGB channels first as float in [0, 1], the rest as is."""
        import torch

        outer = self

        class _Frames(torch.utils.data.Dataset):
            def __len__(self):
                return len(outer)

            def __getitem__(self, i):
                f = outer[i]
                return {
                    "rgb": torch.from_numpy(f["rgb"].copy()).permute(2, 0, 1).float() / 255.0,
                    "segmentation": torch.from_numpy(f["segmentation"].copy()).long(),
                    "speed": torch.tensor(f["speed"]),
                    "command": torch.tensor(f["command"]),
                    "intentions": torch.from_numpy(f["intentions"]),
                    "controls": torch.from_numpy(f["controls"]),
                }

        return _Frames()

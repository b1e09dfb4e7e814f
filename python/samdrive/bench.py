"""The paper's benchmarks for Python policies: ``samdrive.bench.run``,
and two drivers' results compared episode by episode:
``samdrive.bench.compare``.

A policy is driven through the same runner as the ``bench`` binary's
networks (episodes side by side in lockstep, worlds and cameras on Rust
threads), judged by the same rules, and filed in the same place and
format — ``results/<suite>/<name>/episodes.jsonl`` with the tables beside
it — so ``bench report`` shows it next to the expert, SAM and the paper's
numbers, and ``compare`` pairs it with another driver episode by
episode. A run that is stopped (Ctrl-C, a policy that raises) keeps every
finished episode; running it again resumes.

Two kinds of policy:

- per frame (the default): ``policy(obs) -> [steer, throttle, brake]``
  with ``obs`` as ``DrivingEnv`` gives it (``rgb``, ``segmentation``,
  ``speed``, ``command``, ``intentions``; ``expert`` too when
  ``privileged=True``);
- batched (``batched=True``, for networks): ``policy(batch) -> (B, 3)``
  with ``batch`` the same keys stacked over the ``B`` lockstep slots plus
  ``live`` (False where a slot is empty; its action is ignored).

A policy object may have ``reset(slot, episode)``, called when lockstep
slot ``slot`` starts an episode (``episode``: town, weather, start, goal,
vehicles, pedestrians, seed) — where a per-episode memory is cleared.
"""

import inspect
import json
import os

import numpy as np

from . import _native
from .env import COMMANDS, H, W

# The benchmark commands and the suite each runs on.
_SUITES = {
    "nocrash": "nocrash",
    "traffic-light": "nocrash",
    "traffic-school": "nocrash",
    "corl2017": "corl2017",
    "corl2017-sam": "corl2017-sam",
}


class _Adapter:
    """What the native runner calls: ``act(batch)`` once per frame with
    flat bytes and lists, ``reset(slot, episode)`` per new episode."""

    def __init__(self, policy, batched, camera, privileged):
        self._policy = policy
        self._batched = batched
        self._camera = camera
        self._privileged = privileged
        self._reset = getattr(policy, "reset", None)

    def reset(self, slot, episode):
        if callable(self._reset):
            self._reset(slot, episode)

    def _arrays(self, raw):
        n = len(raw["live"])
        b = {
            "live": np.array(raw["live"], dtype=bool),
            "speed": np.array(raw["speed"], dtype=np.float32).reshape(n, 1),
            "command": np.array([COMMANDS.index(c) for c in raw["command"]], dtype=np.int64),
            "intentions": np.array(raw["intentions"], dtype=np.float32).reshape(n, 3),
        }
        if self._camera:
            b["rgb"] = np.frombuffer(raw["rgb"], np.uint8).reshape(n, H, W, 3)
            b["segmentation"] = np.frombuffer(raw["segmentation"], np.uint8).reshape(n, H, W)
        if self._privileged:
            b["expert"] = np.array(raw["expert"], dtype=np.float32).reshape(n, 3)
        return b

    def act(self, raw):
        b = self._arrays(raw)
        n = len(b["live"])
        if self._batched:
            out = np.asarray(self._policy(b), dtype=np.float64)
            if out.shape != (n, 3):
                raise ValueError(
                    f"a batched policy must return shape ({n}, 3), got {out.shape}")
        else:
            out = np.zeros((n, 3))
            out[:, 2] = 1.0
            for k in np.flatnonzero(b["live"]):
                obs = {key: v[k] for key, v in b.items() if key != "live"}
                obs["command"] = int(obs["command"])
                a = np.asarray(self._policy(obs), dtype=np.float64).reshape(-1)
                if a.shape != (3,):
                    raise ValueError(
                        f"a policy must return [steer, throttle, brake], got shape {a.shape}")
                out[k] = a
        if not np.all(np.isfinite(out)):
            raise ValueError("the policy returned a NaN or infinite action")
        return [tuple(r) for r in out]


def _names(v):
    if v is None:
        return []
    if isinstance(v, str):
        return [s.strip() for s in v.split(",") if s.strip()]
    return [str(s) for s in v]


def run(policy, benchmark="nocrash", *, name="python", results="results",
        conditions=None, traffic=None, routes=None, reps=3, seed=0, batch=16,
        workers=None, batched=False, camera=True, privileged=False,
        videos="failures", shard=None, identity=None):
    """Scores ``policy`` on ``benchmark`` (``nocrash``, ``traffic-light``,
    ``traffic-school``, ``corl2017`` or ``corl2017-sam``) as ``bench <benchmark> --driver``
    would, filing its episodes under ``results/<suite>/<name>/``.

    ``conditions`` and ``traffic`` filter by name (lists or
    comma-separated strings), ``routes`` is a range of pose indices
    (``range(0, 5)`` or ``(0, 5)``), ``reps`` the repetitions (each with
    its own traffic seeds from ``seed``), ``batch`` the episodes driven in
    lockstep, ``workers`` the threads stepping them (default: the cores),
    ``camera=False`` drives without images (faster; the policy gets no
    ``rgb``/``segmentation``), ``privileged=True`` adds the expert's
    action as ``expert``, ``videos`` is ``none``, ``failures`` or ``all``,
    ``shard`` is ``"I/N"`` or ``"env"`` as for ``bench --shard``.

    The folder records which driver wrote it (``driver.txt``) and refuses
    a run of another under the same ``name``, so that a resumed run never
    mixes two policies' episodes in one table: ``identity`` is that
    driver's line, by default the policy's qualified name and whether it
    sees the camera and the expert. The qualified name includes the
    module, so a policy run from a script (``__main__``) and the same one
    imported are two drivers. Pass an identity that changes with what the
    name does not say — a checkpoint's checksum — to have a folder of
    other weights refused too.

    Returns a dict: ``episodes`` (run now), ``recorded`` (of the plan, in
    all), ``frames_per_s``, ``seconds``, ``dir`` and ``tables`` (the
    markdown ``bench`` prints). ``records(dir)`` reads the episodes back.
    """
    if benchmark not in _SUITES:
        raise ValueError(f"benchmark {benchmark!r}: one of {sorted(_SUITES)}")
    if not callable(policy):
        raise TypeError("policy must be callable: policy(obs) -> [steer, throttle, brake]")
    if routes is not None:
        if isinstance(routes, range):
            if routes.step != 1:
                raise ValueError("routes: a range with step 1")
            routes = (routes.start, routes.stop)
        routes = (int(routes[0]), int(routes[1]))
    if workers is None:
        workers = os.cpu_count() or 1
    if identity is None:
        identity = _identity(policy, camera, privileged)
    identity = " ".join(str(identity).split())
    if not identity:
        raise ValueError("identity: an empty string names no driver")
    adapter = _Adapter(policy, batched, camera, privileged)
    return dict(_native.run_suite(
        adapter, _SUITES[benchmark], benchmark, str(name), str(results),
        _names(conditions), _names(traffic), routes, int(reps), int(seed),
        int(workers), int(batch), bool(camera), bool(privileged), str(videos), shard,
        identity))


def _identity(policy, camera, privileged):
    """A policy's default identity: ``python module.Qualname`` of the
    function (or of the class of a callable object) and its inputs."""
    target = policy if inspect.isroutine(policy) else type(policy)
    module = getattr(target, "__module__", None) or "?"
    name = getattr(target, "__qualname__", None) or type(target).__name__
    return f"python {module}.{name} camera={bool(camera)} privileged={bool(privileged)}"


def records(dir):
    """The episode records of a results directory (every shard's file) as
    dicts: key, world, end, success, distances, infraction counts."""
    return [json.loads(line) for line in _native.records(str(dir))]


def report(results="results"):
    """The tables of every driver under ``results`` beside the paper's
    numbers, as markdown (what ``bench report`` prints)."""
    return _native.report(str(results))


def compare(a, b, *, reps=None, scores=None, suite="nocrash", maps=None):
    """Two drivers' results folders (``results/<suite>/<name>``) compared
    episode by episode, as ``bench compare A B`` does: episodes with the
    same route, weather, traffic task, repetition and traffic seed are
    paired, and for each score the pairs are counted by who passed them,
    with McNemar's exact two-sided p and a sign test over routes (a route's
    episodes in other weathers and traffic are not independent, so this is
    the stricter test).

    ``reps=(i, j)`` compares repetition ``i`` of ``a`` with repetition
    ``j`` of ``b`` (0-based; ``a`` and ``b`` may be one folder: two
    repetitions of one driver differ only in the traffic). ``scores`` is a
    list (or comma-separated string) of ``no-crash``, ``traffic-light``,
    ``traffic-school``, ``success`` (default: the suite's own). ``maps``,
    a folder: each score's map of who is ahead on which route is written
    there, one PNG per town (``<score>-<town>.png``).

    Returns a dict: ``a``, ``b`` (the sides' names), ``scores`` (one dict
    per score with pairs: ``score``, ``title``, ``columns`` and ``total``
    with ``pairs``, ``both``, ``only_a``, ``only_b``, ``neither``, ``p``
    and ``ln_p``, its natural logarithm, finite where ``p`` underflows;
    ``routes`` with ``a_ahead``, ``b_ahead``, ``even``, ``p``, ``ln_p``;
    ``route_leads``, each route's counts with ``town``, ``start``, ``goal``
    and ``lead`` (pairs passed by ``a`` only less those by ``b`` only);
    ``unmatched_a``, ``unmatched_b``, ``other_seed``), ``without_pairs``,
    ``tables`` (the markdown ``bench compare`` prints) and, with ``maps``,
    ``maps`` (the files written). Raises ``ValueError`` naming what is
    wrong: bad ``reps``, an unknown score or suite, a folder without
    records, sides of which nothing pairs; ``OSError`` when a map cannot
    be written.
    """
    if reps is not None:
        ok = isinstance(reps, (tuple, list)) and len(reps) == 2 and all(
            isinstance(r, (int, np.integer)) and not isinstance(r, bool) and 0 <= r < 2**32
            for r in reps)
        if not ok:
            raise ValueError(
                f"reps: a pair of repetitions (0-based, of a and of b), not {reps!r}")
        reps = (int(reps[0]), int(reps[1]))
    c = dict(_native.compare(str(a), str(b), reps, _names(scores), str(suite),
                             None if maps is None else str(maps)))
    if "maps" in c:
        c["maps"] = [str(p) for p in c["maps"]]
    return c

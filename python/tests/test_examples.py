"""The cluster examples in examples/: data-parallel training with
PyTorch's DDP (two gloo processes, a few steps) and a benchmark sharded
over a local Ray instance, whose merged records are the unsharded run's."""

import json
import math
import os
import pathlib
import subprocess
import sys

import pytest

import samdrive

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"


def test_ddp_example_trains_with_two_processes(collection, tmp_path):
    data, _ = collection
    out = tmp_path / "ddp"
    env = dict(os.environ, OMP_NUM_THREADS="1")
    run = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
         str(EXAMPLES / "ddp_train.py"), "--data", str(data), "--steps", "3", "--batch", "4",
         "--out", str(out)],
        env=env, capture_output=True, text=True, timeout=300,
    )
    # What torchrun and its workers said, should they fail.
    assert run.returncode == 0, run.stderr[-4000:]
    log = [json.loads(line) for line in (out / "ddp.jsonl").read_text().splitlines()]
    assert [r["step"] for r in log] == [1, 2, 3]
    # Two processes of 4 frames each per step.
    assert [r["frames"] for r in log] == [8, 16, 24]
    assert all(math.isfinite(r["loss"]) and r["loss"] > 0 for r in log)
    assert (out / "ddp.pt").stat().st_size > 0


def test_ray_shards_merge_to_the_unsharded_run(tmp_path):
    ray = pytest.importorskip("ray", reason="Ray is not installed (.ci/run installs it)")
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(EXAMPLES)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep) if p])
    sys.path.insert(0, str(EXAMPLES))
    import ray_nocrash

    kw = dict(name="x", conditions="Training", traffic="Empty", routes=(3, 4), reps=1,
              camera=False, videos="none")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        counts, md = ray_nocrash.run(2, tmp_path / "sharded", **kw)
    finally:
        ray.shutdown()
    assert counts == [2, 2]
    files = sorted(p.name for p in (tmp_path / "sharded" / "nocrash" / "x").glob("*.jsonl"))
    assert files == ["episodes.shard-0-of-2.jsonl", "episodes.shard-1-of-2.jsonl"]
    plain = samdrive.bench.run(lambda o: o["expert"], results=tmp_path / "plain",
                               privileged=True, workers=1, **kw)
    key = lambda r: (r["weather"], r["pose"])  # noqa: E731
    assert sorted(samdrive.bench.records(tmp_path / "sharded" / "nocrash" / "x"), key=key) == \
        sorted(samdrive.bench.records(plain["dir"]), key=key)
    assert samdrive.bench.report(tmp_path / "sharded") == samdrive.bench.report(tmp_path / "plain")

"""A benchmark spread over a Ray cluster: each shard of the plan is one
Ray task running ``samdrive.bench.run(..., shard="I/N")``, all writing
into one results directory (a shared file system on a real cluster),
each into its own ``episodes.shard-I-of-N.jsonl``; the tables read every
shard's file, so they are exactly those of an unsharded run.

    python examples/ray_nocrash.py --shards 8 --address auto   # a running cluster
    python examples/ray_nocrash.py --shards 2 --cpus 2         # a local Ray

The policy here is the expert through ``privileged=True`` (a stand-in:
put your own policy in ``make_policy``, e.g. a torch network loaded
inside the task). The ``bench`` binary's own drivers shard the same way
(``bench nocrash --driver sam --shard I/N``; see examples/slurm_nocrash.sh).
"""

import argparse
import pathlib

import ray

import samdrive


def make_policy():
    """The policy each task drives with (built inside the task, so it can
    hold anything that does not pickle)."""
    return lambda obs: obs["expert"]


@ray.remote(num_cpus=1)
def shard_task(index, count, results, kw):
    policy = make_policy()
    r = samdrive.bench.run(policy, shard=f"{index}/{count}", results=results,
                           workers=1, privileged=True, **kw)
    return r["episodes"]


def run(shards, results, **kw):
    """Runs every shard as a Ray task; returns the episodes each ran and
    the merged tables (markdown)."""
    results = str(pathlib.Path(results).resolve())
    counts = ray.get([shard_task.remote(i, shards, results, kw) for i in range(shards)])
    return counts, samdrive.bench.report(results)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--shards", type=int, default=2)
    p.add_argument("--address", default=None, help="a Ray cluster ('auto'), or a local one")
    p.add_argument("--cpus", type=int, default=None, help="CPUs of a local Ray")
    p.add_argument("--results", default="results")
    p.add_argument("--name", default="expert-ray")
    p.add_argument("--routes", default=None, help="A..B, e.g. 0..5")
    p.add_argument("--reps", type=int, default=1)
    a = p.parse_args()
    ray.init(address=a.address, num_cpus=a.cpus if a.address is None else None)
    kw = dict(name=a.name, reps=a.reps, videos="none", camera=False)
    if a.routes:
        lo, hi = a.routes.split("..")
        kw["routes"] = (int(lo), int(hi))
    counts, md = run(a.shards, a.results, **kw)
    print(f"episodes per shard: {counts}")
    print(md)


if __name__ == "__main__":
    main()

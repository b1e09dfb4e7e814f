"""``samdrive.bench``: Python policies on the benchmarks, through the same
runner, judge, records and tables as the ``bench`` binary."""

import json

import numpy as np
import pytest

import samdrive

# One route of NoCrash's Training condition without traffic: 4 episodes
# (one per training weather), no camera, so that each run takes seconds.
SMALL = dict(conditions="Training", traffic="Empty", routes=(3, 4), reps=1,
             camera=False, videos="none", batch=3, workers=2)


def expert(obs):
    return obs["expert"]


def test_the_expert_as_a_python_policy_matches_its_own_episode(tmp_path):
    r = samdrive.bench.run(expert, name="py-expert", results=tmp_path, privileged=True, **SMALL)
    assert r["episodes"] == 4 and r["recorded"] == 4
    assert "py-expert" in r["tables"] and "NoCrash success rate" in r["tables"]
    recs = samdrive.bench.records(r["dir"])
    assert sorted(x["weather"] for x in recs) == [1, 3, 6, 8]
    assert all(x["success"] for x in recs), recs
    # The same world driven through the Gymnasium env by the expert: the
    # same end, time and infraction counts.
    rec = recs[0]
    env = samdrive.DrivingEnv(town=rec["town"], weather=rec["weather"], camera=False)
    env.reset(options={"start": rec["start"], "goal": rec["goal"], "seed": rec["seed"],
                       "vehicles": 0, "pedestrians": 0})
    act = samdrive.expert_policy(env)
    while True:
        _, _, term, trunc, info = env.step(act(None))
        if term or trunc:
            break
    assert info["end"] == rec["end"]
    assert info["time_s"] == pytest.approx(rec["time_s"])
    assert info["counts"] == rec["counts"]


def test_batched_and_per_frame_policies_give_the_same_records(tmp_path):
    resets = []

    class Batched:
        def __call__(self, batch):
            assert batch["speed"].shape == (3, 1) and batch["live"].dtype == bool
            return batch["expert"]

        def reset(self, slot, episode):
            resets.append((slot, episode["weather"]))

    a = samdrive.bench.run(Batched(), name="a", results=tmp_path, batched=True,
                           privileged=True, **SMALL)
    b = samdrive.bench.run(expert, name="b", results=tmp_path, privileged=True, **SMALL)
    key = lambda r: (r["weather"], r["pose"])  # noqa: E731
    assert sorted(samdrive.bench.records(a["dir"]), key=key) == \
        sorted(samdrive.bench.records(b["dir"]), key=key)
    assert sorted(w for _, w in resets) == [1, 3, 6, 8]
    assert all(0 <= s < 3 for s, _ in resets)
    md = samdrive.bench.report(tmp_path)
    assert "| a |" in md and "| b |" in md and "SAM" in md


def test_a_policy_that_raises_stops_the_run_and_a_rerun_resumes(tmp_path):
    calls = {"n": 0}

    def flaky(obs):
        calls["n"] += 1
        if calls["n"] == 1500:
            raise KeyError("boom")
        return obs["expert"]

    with pytest.raises(KeyError, match="boom"):
        samdrive.bench.run(flaky, name="flaky", results=tmp_path, privileged=True, **SMALL)
    path = tmp_path / "nocrash" / "flaky" / "episodes.jsonl"
    kept = [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
    assert len(kept) < 4
    r = samdrive.bench.run(flaky, name="flaky", results=tmp_path, privileged=True, **SMALL)
    assert r["episodes"] == 4 - len(kept) and r["recorded"] == 4


def test_camera_frames_reach_the_policy(tmp_path):
    seen = []

    def look(obs):
        if len(seen) == 20:
            raise RuntimeError("stop here")
        seen.append((obs["rgb"].shape, obs["segmentation"].shape, int(obs["command"])))
        return [0.0, 0.0, 1.0]

    small = dict(SMALL, camera=True, batch=1, workers=1)
    with pytest.raises(RuntimeError, match="stop here"):
        samdrive.bench.run(look, name="look", results=tmp_path, **small)
    assert {x[0] for x in seen} == {(88, 200, 3)}
    assert {x[1] for x in seen} == {(88, 200)}
    assert all(0 <= x[2] < 5 for x in seen)


def test_bad_arguments_raise_clear_errors(tmp_path):
    with pytest.raises(ValueError, match="benchmark 'nocrsh'"):
        samdrive.bench.run(expert, "nocrsh", results=tmp_path)
    with pytest.raises(ValueError, match="no episode matches"):
        samdrive.bench.run(expert, results=tmp_path, conditions="Nowhere")
    with pytest.raises(ValueError, match="Empty task only"):
        samdrive.bench.run(expert, "traffic-light", results=tmp_path, traffic="Dense")
    with pytest.raises(ValueError, match="videos"):
        samdrive.bench.run(expert, results=tmp_path, videos="some")
    with pytest.raises(ValueError, match="shard"):
        samdrive.bench.run(expert, results=tmp_path, shard="3/2")
    with pytest.raises(ValueError, match="a folder name"):
        samdrive.bench.run(expert, results=tmp_path, name="../x")
    with pytest.raises(ValueError, match=r"\[steer, throttle, brake\]"):
        samdrive.bench.run(lambda o: [0.0, 1.0], results=tmp_path, name="short", **SMALL)
    with pytest.raises(ValueError, match="NaN"):
        samdrive.bench.run(lambda o: [np.nan, 1.0, 0.0], results=tmp_path, name="nan", **SMALL)
    with pytest.raises(TypeError, match="callable"):
        samdrive.bench.run(42, results=tmp_path)


def test_corl2017_as_sam_ran_it(tmp_path):
    # The SAM repository's CoRL suite: navigation without traffic is
    # "Static", and its timeout is 5 km/h + 10 s.
    r = samdrive.bench.run(expert, "corl2017-sam", name="py-expert", results=tmp_path,
                           privileged=True, conditions="Training", traffic="Static",
                           routes=(3, 4), reps=1, camera=False, videos="none", batch=2)
    assert r["episodes"] == 4 and "Training Static" in r["tables"]
    recs = samdrive.bench.records(r["dir"])
    assert {x["task"] for x in recs} == {"Static"}
    for x in recs:
        assert x["timeout_s"] == pytest.approx(x["route_m"] / 1000 * 720 + 10)
        assert x["success"], x


def test_two_drivers_compare_episode_by_episode(tmp_path):
    samdrive.bench.run(expert, name="expert", results=tmp_path, privileged=True, **SMALL)
    samdrive.bench.run(lambda o: [0.0, 0.0, 1.0], name="parked", results=tmp_path, **SMALL)
    a, b = tmp_path / "nocrash" / "expert", tmp_path / "nocrash" / "parked"
    c = samdrive.bench.compare(a, b, scores="no-crash,traffic-school")
    assert (c["a"], c["b"]) == ("expert", "parked")
    assert [s["score"] for s in c["scores"]] == ["no-crash", "traffic-school"]
    t = c["scores"][0]["total"]
    assert (t["pairs"], t["both"], t["only_a"], t["only_b"], t["neither"]) == (4, 0, 4, 0, 0)
    # McNemar: 4 of 4 one-sided pairs to A, two-sided 2 / 2^4.
    assert t["p"] == pytest.approx(0.125) and t["ln_p"] == pytest.approx(np.log(0.125))
    [col] = c["scores"][0]["columns"]
    assert (col["condition"], col["traffic"], col["pairs"]) == ("Training", "Empty", 4)
    routes = c["scores"][0]["routes"]
    assert (routes["a_ahead"], routes["b_ahead"], routes["even"]) == (1, 0, 0)
    [lead] = c["scores"][0]["route_leads"]
    assert (lead["town"], lead["lead"], lead["only_a"], lead["pairs"]) == ("Town01", 4, 4, 4)
    assert "A = expert, B = parked" in c["tables"]
    # One driver's repetition with itself: every pair passed by both.
    same = samdrive.bench.compare(a, a, reps=(0, 0), scores=["no-crash"])
    assert same["a"] == "expert (rep 0)" and same["scores"][0]["total"]["both"] == 4
    with pytest.raises(ValueError, match='score "nocrash": one of no-crash'):
        samdrive.bench.compare(a, b, scores="nocrash")
    with pytest.raises(ValueError, match=r"\(repetition 1\): no episode of one has a partner"):
        samdrive.bench.compare(a, b, reps=(0, 1))
    for bad in [(0,), (0, -1), (0, 1.5), "01", (True, 0), (0, 2**32)]:
        with pytest.raises(ValueError, match="reps: a pair of repetitions"):
            samdrive.bench.compare(a, b, reps=bad)
    # The lead maps: one per score and town, listed (their colours: bench/tests/run.rs).
    m = samdrive.bench.compare(a, b, scores="no-crash", maps=tmp_path / "maps")
    assert m["maps"] == [str(tmp_path / "maps" / "no-crash-Town01.png")]
    with open(m["maps"][0], "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    with pytest.raises(ValueError, match="no episodes.jsonl"):
        samdrive.bench.compare(a, tmp_path / "nowhere")


def test_another_policy_under_the_same_name_is_refused(tmp_path):
    one = SMALL
    samdrive.bench.run(expert, name="mine", results=tmp_path, privileged=True, **one)
    driver = (tmp_path / "nocrash" / "mine" / "driver.txt").read_text()
    assert "expert" in driver and "privileged=True" in driver, driver

    def other(obs):
        return [0.0, 0.0, 1.0]

    with pytest.raises(ValueError, match="driven by"):
        samdrive.bench.run(other, name="mine", results=tmp_path, **one)
    # The same policy again resumes (nothing left to drive).
    r = samdrive.bench.run(expert, name="mine", results=tmp_path, privileged=True, **one)
    assert r["episodes"] == 0 and r["recorded"] == 4
    # An explicit identity names what the policy's name does not.
    r = samdrive.bench.run(expert, name="ckpt", results=tmp_path, privileged=True,
                           identity="expert weights abc", **one)
    assert (tmp_path / "nocrash" / "ckpt" / "driver.txt").read_text() == "expert weights abc\n"
    with pytest.raises(ValueError, match="identity"):
        samdrive.bench.run(expert, name="blank", results=tmp_path, identity="  ", **one)

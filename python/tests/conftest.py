"""Shared set-up for the Python package's tests: a tiny collection made by
the workspace's own `sim` binary (the one `cargo test` or `cargo build`
left in target/)."""

import os
import pathlib
import shutil
import subprocess

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]


def sim_binary():
    for profile in ("release", "debug"):
        p = ROOT / "target" / profile / "sim"
        if p.exists():
            return p
    return None


@pytest.fixture(scope="session")
def collection(tmp_path_factory):
    sim = sim_binary()
    if sim is None:
        pytest.skip("no target/*/sim binary: run `cargo build --release -p sim` first")
    out = tmp_path_factory.mktemp("collection") / "train"
    env = dict(os.environ, XDG_RUNTIME_DIR=os.environ.get("XDG_RUNTIME_DIR", "/tmp"))
    subprocess.run(
        [str(sim), "collect", "--hours", "0.005", "--episode-seconds", "8..10",
         "--vehicles", "5..5", "--pedestrians", "5..5", "--workers", "1", "--out", str(out)],
        check=True, env=env, capture_output=True,
    )
    verify = subprocess.run([str(sim), "dataset", "verify", str(out)], check=True,
                            env=env, capture_output=True, text=True)
    yield out, verify.stdout + verify.stderr
    shutil.rmtree(out, ignore_errors=True)

"""The collector's files as numpy arrays: as many frames as `sim dataset
verify` decodes, of the right shapes, and the torch adapter."""

import re

import numpy as np
import pytest

import samdrive


def test_reads_every_frame_verify_counts(collection):
    out, verify = collection
    ds = samdrive.Dataset(out)
    frames = int(re.search(r"(\d[\d,]*) frames", verify).group(1).replace(",", ""))
    assert len(ds) == frames > 0
    f = ds[len(ds) - 1]
    assert f["rgb"].shape == (88, 200, 3) and f["rgb"].dtype == np.uint8
    assert f["segmentation"].shape == (88, 200) and f["segmentation"].max() <= 5
    assert f["command"] in (0, 2, 3, 4, 5)
    assert f["controls"].shape == (3,) and -1 <= f["controls"][0] <= 1
    assert ds[-1]["speed"] == f["speed"]
    meta = ds.episodes()[0][1]
    assert meta["town"] == "Town01"
    spans = ds.spans()
    assert [p for p, _, _ in spans] == [p for p, _ in ds.episodes()]
    assert spans[0][1] == 0 and sum(n for _, _, n in spans) == len(ds)
    assert all(a + n == b for (_, a, n), (_, b, _) in zip(spans, spans[1:]))


def test_bad_indices_and_folders_are_named(collection, tmp_path):
    out, _ = collection
    ds = samdrive.Dataset(out)
    with pytest.raises(IndexError, match="frame"):
        ds[len(ds)]
    with pytest.raises(FileNotFoundError, match="no episode files"):
        samdrive.Dataset(tmp_path)


def test_torch_adapter_gives_tensors(collection):
    torch = pytest.importorskip("torch")
    out, _ = collection
    frames = samdrive.Dataset(out).torch()
    loader = torch.utils.data.DataLoader(frames, batch_size=4)
    batch = next(iter(loader))
    assert batch["rgb"].shape == (4, 3, 88, 200)
    assert float(batch["rgb"].max()) <= 1.0


def test_it_pickles_and_reads_the_same_frames_in_worker_processes(collection):
    import multiprocessing
    import pickle

    out, _ = collection
    ds = samdrive.Dataset(out)
    _ = ds[0]
    again = pickle.loads(pickle.dumps(ds))
    assert np.array_equal(again[len(ds) - 1]["rgb"], ds[len(ds) - 1]["rgb"])
    with multiprocessing.get_context("fork").Pool(2) as pool:
        speeds = pool.map(_speed_of, [(ds, i) for i in range(len(ds))])
    assert speeds == [float(ds[i]["speed"]) for i in range(len(ds))]


def _speed_of(args):
    ds, i = args
    return float(ds[i]["speed"])

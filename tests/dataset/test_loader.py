"""WindowedDataset: LeRobot delta_timestamps semantics over the frame cache."""

from __future__ import annotations

import os

import numpy as np
import pytest
import torch

from robo.dataset.features import image_key
from robo.dataset.loader import WindowedDataset
from robo.dataset.reader import LeRobotDataset
from robo.errors import RoboError

CAM = image_key("top")


@pytest.fixture
def windows():
    return {"observation.state": [-2 / 30, -1 / 30, 0], CAM: [-1 / 30, 0], "action": [k / 30 for k in range(4)]}


def test_windows_padding_and_values(base_dataset, windows, tmp_path):
    ds = WindowedDataset(base_dataset, windows, cache_dir=tmp_path / "cache", in_memory=False)
    ref = LeRobotDataset(base_dataset)
    assert len(ds) == len(ref) == 55
    # Episode 1 spans 20..34: first frame pads the past, last frames pad the future.
    first = ds[20]
    assert first["observation.state_is_pad"].tolist() == [True, True, False]
    assert first["action_is_pad"].tolist() == [False] * 4
    np.testing.assert_array_equal(first["observation.state"].numpy(),
                                  ref.columns["observation.state"][[20, 20, 20]])
    last = ds[34]
    assert last["action_is_pad"].tolist() == [False, True, True, True]
    np.testing.assert_array_equal(last["action"].numpy(), ref.columns["action"][[34, 34, 34, 34]])
    mid = ds[27]
    np.testing.assert_array_equal(mid["action"].numpy(), ref.columns["action"][27:31])
    assert mid["observation.state"].dtype == torch.float32 and mid["observation.state"].shape == (3, 6)
    assert (mid["index"], mid["episode_index"], mid["frame_index"], mid["task"]) == (27, 1, 7, "push")
    # Images: (T, C, H, W) float in [0, 1], equal to the reader's decoded frames.
    img = mid[CAM]
    assert img.shape == (2, 3, 32, 32) and img.dtype == torch.float32 and 0 <= img.min() and img.max() <= 1
    want = np.stack([ref[26][CAM], ref[27][CAM]]).transpose(0, 3, 1, 2) / 255.0
    np.testing.assert_allclose(img.numpy(), want, atol=1e-6)
    # A camera without a window is the current frame (C, H, W).
    assert mid["observation.images.wrist"].shape == (3, 32, 32)
    # Second construction reuses the on-disk cache.
    assert list((tmp_path / "cache").glob("*.npy"))
    again = WindowedDataset(base_dataset, windows, cache_dir=tmp_path / "cache", in_memory=False)
    np.testing.assert_array_equal(again[27][CAM].numpy(), img.numpy())
    small = WindowedDataset(base_dataset, windows)  # auto: a cache this small stays in RAM
    assert small.in_memory and not isinstance(small.frames[CAM], np.memmap)
    np.testing.assert_array_equal(small[27][CAM].numpy(), img.numpy())


def test_cache_pruning(tmp_path):
    from robo.dataset.loader import prune_cache

    for i, size in enumerate((300, 300, 300)):
        p = tmp_path / f"c{i}.npy"
        p.write_bytes(b"x" * size)
        os.utime(p, (1000 + i, 1000 + i))
    prune_cache(tmp_path, keep=tmp_path / "c0.npy", max_bytes=650)
    assert sorted(p.name for p in tmp_path.glob("*.npy")) == ["c0.npy", "c2.npy"]


def test_dataloader_and_transform(base_dataset, windows):
    calls = []

    def flip(x):
        calls.append(x.shape)
        return x.flip(-1)

    ds = WindowedDataset(base_dataset, windows, image_transform=flip, in_memory=True)
    batch = next(iter(torch.utils.data.DataLoader(ds, batch_size=8, shuffle=True)))
    assert batch["action"].shape == (8, 4, 6) and batch["action_is_pad"].shape == (8, 4)
    assert batch[CAM].shape == (8, 2, 3, 32, 32) and len(batch["task"]) == 8
    assert batch["index"].dtype == torch.int64
    assert calls and calls[0] == (2, 3, 32, 32)


def test_delta_timestamp_errors(base_dataset):
    with pytest.raises(RoboError, match="not a multiple of 1/fps"):
        WindowedDataset(base_dataset, {"action": [0, 0.05]}, video_keys=[])
    with pytest.raises(RoboError, match="unknown feature"):
        WindowedDataset(base_dataset, {"actions": [0]}, video_keys=[])
    ok = WindowedDataset(base_dataset, {"action": [0, 1 / 30 + 5e-5]}, video_keys=[])  # within tolerance
    assert ok[0]["action"].shape == (2, 6)
    assert CAM not in ok[0]


def test_episode_subset(base_dataset):
    ds = WindowedDataset(base_dataset, {"action": [0, 1 / 30]}, video_keys=[], episodes=[2, 0])
    assert len(ds) == 40
    assert ds[0]["episode_index"] == 2 and ds[0]["frame_index"] == 0 and ds[39]["index"] == 19
    assert ds[19]["action_is_pad"].tolist() == [False, True]  # last frame of episode 2
    with pytest.raises(RoboError, match="do not exist"):
        WindowedDataset(base_dataset, video_keys=[], episodes=[3])


def flip(x):
    return x.flip(-1)


@pytest.mark.parametrize("episodes, picks, transform", [
    ([1, 2], [0, 14, 15, 34], None),  # an episode subset: first and last frames of both episodes
    (None, [0, 19, 20, 27, 34, 35, -1], flip),  # every episode boundary, a negative index
])
def test_batch_equals_collated_items(base_dataset, windows, episodes, picks, transform):
    ds = WindowedDataset(base_dataset, windows, in_memory=True, episodes=episodes, image_transform=transform)
    items = [ds[i] for i in picks]
    assert all(type(it["index"]) is int and type(it["timestamp"]) is float and type(it["task"]) is str
               for it in items)
    # padding at both episode ends: the past of first frames, the future of last frames
    assert any(it["observation.state_is_pad"][0] for it in items) and any(it["action_is_pad"][-1] for it in items)
    want = torch.utils.data.default_collate(items)
    got = ds.batch(picks)
    assert list(got) == list(want)
    for key, value in want.items():
        if key == "task":
            assert got[key] == value
        else:
            assert got[key].shape == value.shape, key
            assert torch.equal(got[key].to(value.dtype), value), key
    assert torch.equal(ds[picks][CAM], got[CAM])


def test_without_window_tables(base_dataset, windows, monkeypatch):
    """Datasets too large for precomputed window tables clamp each window on the fly."""
    from robo.dataset import loader

    ref = WindowedDataset(base_dataset, windows, in_memory=True, episodes=[2, 1])
    monkeypatch.setattr(loader, "TABLE_BYTES", 0)
    ds = WindowedDataset(base_dataset, windows, in_memory=True, episodes=[2, 1])
    assert all(f.table is None for f in ds._fields)
    picks = [0, 19, 20, 34, -1]
    for i in picks:
        for key, value in ref[i].items():
            assert torch.equal(ds[i][key], value) if torch.is_tensor(value) else ds[i][key] == value, key
    for key, value in ref.batch(picks).items():
        assert torch.equal(ds.batch(picks)[key], value) if torch.is_tensor(value) else ds.batch(picks)[key] == value


def test_make_loader(base_dataset, windows):
    from robo.dataset.loader import make_loader

    ds = WindowedDataset(base_dataset, windows, in_memory=True, episodes=[1, 2])
    batches = list(make_loader(ds, batch_size=8, shuffle=True, generator=torch.Generator().manual_seed(0)))
    assert sum(len(b["index"]) for b in batches) == len(ds) == 35
    assert sorted(torch.cat([b["index"] for b in batches]).tolist()) == list(range(20, 55))
    assert batches[0][CAM].shape == (8, 2, 3, 32, 32)


def test_a_torn_frame_cache_is_decoded_again_never_read(base_dataset, windows, tmp_path, monkeypatch):
    """A cache file of the right shape whose bytes were torn (zeros where a crash lost pages) or
    whose manifest is missing is rebuilt from the videos; publishing it fsyncs the file."""
    from robo import atomic

    synced = []
    real = atomic.fsync_file
    monkeypatch.setattr(atomic, "fsync_file", lambda p: (synced.append(str(p)), real(p))[1])
    cache = tmp_path / "cache"
    first = WindowedDataset(base_dataset, windows, cache_dir=cache, in_memory=False)
    good = first.batch(list(range(len(first))))[CAM].clone()
    npy = next(cache.glob("*.npy"))
    assert any(npy.name in s for s in synced) and npy.with_suffix(".json").is_file()
    del first
    data = bytearray(npy.read_bytes())
    data[len(data) // 2: len(data) // 2 + 4096] = bytes(4096)  # same size, a page of zeros
    npy.write_bytes(bytes(data))
    torn = WindowedDataset(base_dataset, windows, cache_dir=cache, in_memory=False)
    assert torch.equal(torn.batch(list(range(len(torn))))[CAM], good)
    del torn
    npy.with_suffix(".json").unlink()  # a crash between the file and its manifest
    again = WindowedDataset(base_dataset, windows, cache_dir=cache, in_memory=False)
    assert torch.equal(again.batch(list(range(len(again))))[CAM], good)

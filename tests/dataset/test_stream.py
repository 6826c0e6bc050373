"""The loader at camera resolution: frames scaled while decoding, streaming without a cache."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from robo.dataset.loader import WindowedDataset
from robo.dataset.stream import StreamingBatches, StreamOrder, episode_keyframes, segments
from robo.dataset.synthetic import make_dataset
from robo.errors import RoboError
from robo.policy.base import resize_images
from robo.train.config import LoaderConfig
from robo.train.data import windowed_dataset

CAM = "observation.images.top"
WINDOWS = {"observation.state": [-1 / 30, 0.0], "action": [k / 30 for k in range(6)],
           CAM: [-1 / 30, 0.0], "observation.images.wrist": [-1 / 30, 0.0]}


@pytest.fixture(scope="module")
def uneven(tmp_path_factory):
    """Episodes of uneven lengths (one shorter than a segment), two cameras, GOP 2."""
    return make_dataset(tmp_path_factory.mktemp("stream") / "ds", episodes=4, frames=[50, 37, 80, 9], size=32)


def loader(**kw) -> LoaderConfig:
    base = dict(mode="auto", cache_gb=None, workers=2, segment_frames=16, shuffle_segments=3)
    return LoaderConfig(**{**base, **kw})


def stream(ds, start=0, end=30, seed=0, workers=2, batch=16, rank=0, world=1):
    return [b for b in StreamingBatches(ds, batch, seed, start, end, rank=rank, world=world, workers=workers,
                                        segment_frames=16, shuffle_segments=3)]


def test_streamed_batches_are_the_cached_loaders_tensors_and_each_epoch_reads_every_window_once(uneven):
    cached = WindowedDataset(uneven, WINDOWS, in_memory=True)
    streamed = WindowedDataset(uneven, WINDOWS, cache=False)
    n = len(cached)
    batches = stream(streamed, end=-(-3 * n // 16))  # three epochs
    for b in batches:
        ref = cached.batch_at(b["index"].numpy())
        assert b["task"] == ref["task"]
        for key, value in ref.items():
            if key != "task":
                assert torch.equal(b[key], value), key  # the same decoder on the same frames: exact
    rows = np.concatenate([b["index"].numpy() for b in batches])
    for epoch in range(2):
        assert sorted(rows[epoch * n:(epoch + 1) * n].tolist()) == list(range(n))
    assert not np.array_equal(rows[:n], np.arange(n))  # shuffled
    with pytest.raises(RoboError, match="without a frame cache"):
        streamed[0]


def test_segments_start_at_key_frames_and_decode_forward_only(uneven):
    ds = WindowedDataset(uneven, WINDOWS, cache=False)
    keys = episode_keyframes(ds)
    segs = segments(ds, 16, keys)
    starts = set(np.concatenate(list(keys.values())).tolist())
    assert set(segs.frame_lo.tolist()) <= starts
    # every window lies in its segment's decoded frames (obs offsets -1, 0, clamped to the episode)
    ep_lo = {int(e["dataset_from_index"]): int(e["dataset_to_index"]) for e in ds.meta.episodes}
    for s_lo, s_hi, f_lo, f_hi in zip(*segs, strict=True):
        lo = max(k for k in ep_lo if k <= s_lo)
        need = np.clip(np.arange(s_lo, s_hi)[:, None] + [-1, 0], lo, ep_lo[lo] - 1)
        assert need.min() >= f_lo and need.max() < f_hi
    assert sum(segs.sizes) == len(ds)
    assert (segs.frame_hi - segs.frame_lo).max() <= 16 + 16 // 2 + 1  # the short tail joins its neighbour


def test_the_stream_is_a_function_of_seed_and_step_and_resumes_at_the_same_window(uneven):
    ds = WindowedDataset(uneven, WINDOWS, cache=False)
    full = [b["index"] for b in stream(ds, end=24)]
    tail = [b["index"] for b in stream(ds, start=13, end=24, workers=3)]  # decoding threads do not matter
    assert all(torch.equal(a, b) for a, b in zip(full[13:], tail, strict=True))
    again = [b["index"] for b in stream(ds, end=24, workers=1)]
    assert all(torch.equal(a, b) for a, b in zip(full, again, strict=True))
    other = [b["index"] for b in stream(ds, end=24, seed=1)]
    assert not all(torch.equal(a, b) for a, b in zip(full, other, strict=True))


def test_ranks_read_disjoint_shards_that_together_hold_each_epoch(uneven):
    ds = WindowedDataset(uneven, WINDOWS, cache=False)
    segs = segments(ds, 16, episode_keyframes(ds))
    ranks = [StreamOrder(segs, 3, 16, seed=2, rank=r, world=2) for r in (0, 1)]
    per_epoch = ranks[0].per_epoch
    shards = [np.concatenate([o.chunk_windows(n) for n in range(len(range(o.rank, per_epoch, 2)))]) for o in ranks]
    assert not set(shards[0].tolist()) & set(shards[1].tolist())
    assert sorted(np.concatenate(shards).tolist()) == list(range(len(ds)))
    # the streamed batches follow the rank's order
    first = stream(ds, end=2, seed=2, rank=1, world=2)[0]["index"].numpy()
    assert np.array_equal(first, ranks[1].chunk_windows(0)[:16])


def test_frames_scaled_while_decoding_match_decoding_then_scaling(tmp_path):
    # smooth content (a moving blob) at 120x160, read at 48x64: the cache's swscale bilinear
    # against the policy's own torch resize of full frames (what inference does)
    root = make_dataset(tmp_path / "ds", episodes=2, frames=30, size=(120, 160), motion="bimodal", cameras=("top",))
    full = WindowedDataset(root, {CAM: [0.0]}, in_memory=True)
    small = WindowedDataset(root, {CAM: [0.0]}, in_memory=True, image_size=(48, 64))
    assert small.frame_shape(CAM) == (3, 48, 64) and small.frame_cache_bytes() == len(small) * 3 * 48 * 64
    rows = np.arange(len(full))
    ref = resize_images(full.batch_at(rows)[CAM], (48, 64))
    got = small.batch_at(rows)[CAM]
    err = (got - ref).abs() * 255  # in 8-bit levels; CRF 30 itself differs from the raw frames by ~3
    assert err.mean() < 1.5 and torch.quantile(err.flatten(), 0.99) < 14, (err.mean(), err.max())
    streamed = WindowedDataset(root, {CAM: [0.0]}, cache=False, image_size=(48, 64))
    b = next(iter(StreamingBatches(streamed, 8, 0, 0, 1, segment_frames=8, shuffle_segments=2)))
    assert torch.equal(b[CAM], small.batch_at(b["index"].numpy())[CAM])


def test_a_cache_budget_too_small_falls_back_to_streaming_with_one_line(uneven, tmp_path, capfd):
    ds = windowed_dataset(uneven, WINDOWS, loader=loader(cache_gb=1e-6), cache_dir=tmp_path / "c")
    assert not ds.cached and not (tmp_path / "c").exists()
    lines = [x for x in capfd.readouterr().err.splitlines() if "streaming instead" in x]
    assert len(lines) == 1 and "train.loader.cache_gb" in lines[0]
    roomy = windowed_dataset(uneven, WINDOWS, loader=loader(cache_gb=1.0), cache_dir=tmp_path / "c")
    assert roomy.cached
    with pytest.raises(RoboError, match="train.loader.cache_gb"):
        windowed_dataset(uneven, WINDOWS, loader=loader(mode="cache", cache_gb=1e-6))
    assert not windowed_dataset(uneven, WINDOWS, loader=loader(mode="stream")).cached


def test_loader_schema_rejects_an_unknown_mode():
    from robo.config.schema import Invalid

    with pytest.raises(Invalid, match="mode"):
        dataclasses.replace(loader(), mode="disk")

"""A live frame through a recording's codec looks like the recording's decoded frames."""

from __future__ import annotations

import numpy as np
import pytest

from robo.dataset.video import CodecRoundTrip, EpisodeEncoder, decode_all
from robo.errors import RoboError


def _frames(n: int = 24) -> list[np.ndarray]:
    """A moving cube over a shaded table with some texture: what the task cameras see, roughly."""
    yy, xx = np.mgrid[0:96, 0:96]
    table = np.stack([90 + xx, 80 + yy // 2, 60 + (xx + yy) // 4], -1) + 20 * ((xx // 8 + yy // 8) % 2)[..., None]
    out = []
    for t in range(n):
        f = table.copy()
        f[30 + t: 42 + t, 20 + t: 32 + t] = [210, 40, 35]
        out.append(np.clip(f, 0, 255).astype(np.uint8))
    return out


@pytest.mark.parametrize("codec", ["h264", "libsvtav1"])
def test_round_trip_distorts_frames_as_a_recording_does(tmp_path, codec):
    frames = _frames()
    enc = EpisodeEncoder(tmp_path / "ep.mp4", 96, 96, 30, codec, crf=30, gop=2)
    for f in frames:
        enc.encode(f)
    enc.close()
    recorded, _ = decode_all(tmp_path / "ep.mp4")
    trip = CodecRoundTrip(96, 96, 30, codec, crf=30, gop=2)
    live = [trip(f) for f in frames]

    def err(xs):
        return float(np.mean([np.abs(x.astype(int) - f).mean() for x, f in zip(xs, frames, strict=True)]))

    assert err(live) > 0.5  # the codec was applied, not skipped
    assert err(live) == pytest.approx(err(recorded), rel=0.2), (err(live), err(recorded))
    # not raw frames blurred by some other means: close to the recording's own decoded frames
    assert float(np.mean([np.abs(a.astype(int) - b).mean() for a, b in zip(live, recorded, strict=True)])) < 0.7 * err(
        recorded)


def test_an_unknown_codec_is_refused():
    with pytest.raises(RoboError, match="video_codec 'mjpeg' is not supported"):
        CodecRoundTrip(96, 96, 30, "mjpeg")

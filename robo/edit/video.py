"""Cutting episodes out of a concatenated MP4: remuxed at key frames (no re-encoding), or
re-encoded only when a kept episode does not start on a key frame."""

from __future__ import annotations

from fractions import Fraction
from pathlib import Path

import av
import numpy as np

Segment = tuple[int, int]  # [first, end) frame positions of an episode in its file


def starts_on_keyframes(path: Path, segments: list[Segment], fps: int) -> bool:
    from robo.dataset.video import keyframe_positions

    keys = set(keyframe_positions(path, fps).tolist())
    return all(first in keys for first, _ in segments)


def cut(src: Path, segments: list[Segment], out: Path, fps: int, codec: dict | None) -> str:
    """Write the frames of `segments` of `src` back to back into `out`: "remux" when each starts on a
    key frame, else "reencode" with `codec` ({codec, crf, gop}; the dataset's recording settings)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    if starts_on_keyframes(src, segments, fps):
        _remux(src, segments, out, fps)
        return "remux"
    _reencode(src, segments, out, fps, codec or {"codec": "h264", "crf": 23, "gop": 2})
    return "reencode"


def _remux(src: Path, segments: list[Segment], out: Path, fps: int) -> None:
    with av.open(str(src)) as inp:
        istream = inp.streams.video[0]
        tb = istream.time_base
        # each packet's frame position -> its shift in ticks, for the frames that are kept
        starts, shifts = [], []
        placed = 0
        for first, end in segments:
            starts.append((first, end))
            shifts.append(round((Fraction(placed - first, fps)) / tb))
            placed += end - first
        dst = av.open(str(out), "w", format="mp4")
        try:
            ostream = dst.add_stream_from_template(istream, opaque=True)
            k = 0
            for packet in inp.demux(istream):
                if packet.pts is None:
                    continue
                frame = round(packet.pts * tb * fps)
                while k < len(starts) and frame >= starts[k][1]:
                    k += 1
                if k == len(starts):
                    break
                if frame < starts[k][0]:
                    continue
                packet.pts += shifts[k]
                packet.dts = packet.pts if packet.dts is None else packet.dts + shifts[k]
                packet.stream = ostream
                dst.mux(packet)
        finally:
            dst.close()


def _reencode(src: Path, segments: list[Segment], out: Path, fps: int, codec: dict) -> None:
    from robo.dataset.video import EpisodeEncoder, iter_frames

    wanted = np.zeros(0, bool)
    for first, end in segments:
        if len(wanted) < end:
            wanted = np.concatenate([wanted, np.zeros(end - len(wanted), bool)])
        wanted[first:end] = True
    enc = None
    try:
        for pos, (_t, image) in enumerate(iter_frames(src)):
            if pos >= len(wanted):
                break
            if not wanted[pos]:
                continue
            if enc is None:
                h, w = image.shape[:2]
                enc = EpisodeEncoder(out, w, h, fps, codec=str(codec["codec"]), crf=int(codec["crf"]),
                                     gop=int(codec["gop"]))
            enc.encode(image)
    finally:
        if enc is not None:
            enc.close()

"""MP4 encoding, concatenation (remux, no re-encode), truncation and decoding with PyAV."""

from __future__ import annotations

import os
from fractions import Fraction
from pathlib import Path

import numpy as np

# SVT-AV1 prints a banner per encoder on stderr; keep only its errors.
os.environ.setdefault("SVT_LOG", "1")

import av

from robo.errors import RoboError

CODECS = ("libsvtav1", "h264", "libx264")


def encoder_options(codec: str, crf: int, gop: int) -> tuple[str, dict[str, str]]:
    """(PyAV encoder name, options) for a codec choice; LeRobot's defaults for libsvtav1."""
    if codec == "libsvtav1":
        return "libsvtav1", {"g": str(gop), "crf": str(crf), "preset": "12"}
    if codec in ("h264", "libx264"):
        # No B-frames: pts == dts, so episodes concatenate by a plain time offset.
        return "libx264", {"g": str(gop), "crf": str(crf), "bf": "0", "preset": "veryfast"}
    raise RoboError(f"video_codec {codec!r} is not supported; use one of {', '.join(CODECS)}")


class EpisodeEncoder:
    """Encodes the frames of one episode of one camera into a (staging) MP4 file."""

    def __init__(self, path: Path, width: int, height: int, fps: int, codec: str = "libsvtav1",
                 pix_fmt: str = "yuv420p", crf: int = 30, gop: int = 2):
        name, options = encoder_options(codec, crf, gop)
        if name not in av.codecs_available:
            raise RoboError(f"this PyAV build has no {name} encoder; set video_codec=h264")
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.container = av.open(str(self.path), "w")
        self.stream = self.container.add_stream(name, rate=fps, options=options)
        self.stream.width, self.stream.height, self.stream.pix_fmt = width, height, pix_fmt
        self.stream.time_base = Fraction(1, fps)
        self.pix_fmt = pix_fmt
        self.frames = 0

    def encode(self, image: np.ndarray) -> None:
        frame = av.VideoFrame.from_ndarray(image, format="rgb24").reformat(format=self.pix_fmt)
        frame.pts = self.frames
        for packet in self.stream.encode(frame):
            self.container.mux(packet)
        self.frames += 1

    def close(self) -> int:
        for packet in self.stream.encode():
            self.container.mux(packet)
        self.container.close()
        return self.frames


class CodecRoundTrip:
    """Frames of one camera passed through a recording's codec as they come: what its frames look
    like once decoded, for feeding live renders to a policy trained on decoded ones.

    Frame i is encoded, with the recording's exact encoder options, together with the earlier
    frames of its GOP (as the recording's encoder saw them: a key frame, then predicted ones) and
    decoded. Encoders hold frames back for lookahead, so each frame gets a fresh, flushed encoder,
    and the later frames a recording's lookahead would see are stood in for by one more GOP of
    this frame. The distortion (mean absolute error to the raw frame) is within 20% of a recorded
    file's (tests/dataset/test_video.py: AV1 ~3%, H.264 ~15% more); the bytes differ.
    """

    def __init__(self, width: int, height: int, fps: int, codec: str = "h264", crf: int = 30, gop: int = 2,
                 pix_fmt: str = "yuv420p"):
        self.name, self.options = encoder_options(codec, crf, gop)
        self.size, self.fps, self.gop, self.pix_fmt = (width, height), fps, max(int(gop), 1), pix_fmt
        self.decoder = "h264" if self.name == "libx264" else "libdav1d"
        self.group: list[av.VideoFrame] = []

    def __call__(self, image: np.ndarray) -> np.ndarray:
        """uint8 HxWx3 RGB in, the same frame after encode + decode out."""
        if len(self.group) == self.gop:
            self.group = []
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24").reformat(format=self.pix_fmt)
        self.group.append(frame)
        enc = av.CodecContext.create(self.name, "w")
        enc.width, enc.height = self.size
        enc.pix_fmt, enc.time_base, enc.options = self.pix_fmt, Fraction(1, self.fps), dict(self.options)
        packets = []
        sequence = [*self.group, *[frame] * self.gop]
        for i, f in enumerate(sequence):
            f = f.reformat(format=self.pix_fmt)  # a new frame each time: its pts is its own
            f.pts = i
            packets += enc.encode(f)
        packets += enc.encode(None)
        dec = av.CodecContext.create(self.decoder, "r")
        decoded = [f for p in packets for f in dec.decode(p)] + list(dec.decode(None))
        if len(decoded) != len(sequence):
            raise RoboError(f"{self.name} round trip decoded {len(decoded)} frames of {len(sequence)}")
        return decoded[len(self.group) - 1].to_ndarray(format="rgb24")


def concat_videos(parts: list[tuple[Path, int]], out: Path, fps: int) -> None:
    """Remux `(file, frames_to_keep)` parts one after the other into `out` (no re-encoding).

    Part k starts at the sum of the earlier parts' frame counts / fps, which is what the
    episodes' from_timestamp records. Packets past `frames_to_keep` are dropped (truncation).
    """
    out.parent.mkdir(parents=True, exist_ok=True)
    dst = av.open(str(out), "w", format="mp4")
    ostream = None
    offset_s = Fraction(0)
    try:
        for path, keep in parts:
            with av.open(str(path)) as src:
                istream = src.streams.video[0]
                if ostream is None:
                    ostream = dst.add_stream_from_template(istream, opaque=True)
                tb = istream.time_base
                # in the stream's integer ticks: no Fraction arithmetic per packet
                limit = float((Fraction(keep, fps) - Fraction(1, 2 * fps)) / tb)
                shift = round(offset_s / tb)
                for packet in src.demux(istream):
                    if packet.pts is None or packet.pts > limit:  # flush packet, or past the kept frames
                        continue
                    packet.pts += shift
                    packet.dts = packet.pts if packet.dts is None else packet.dts + shift
                    packet.stream = ostream
                    dst.mux(packet)
            offset_s += Fraction(keep, fps)
    finally:
        dst.close()


def probe(path: Path) -> dict:
    """Decode a whole file: frame count, frame times (s) and resolution. Raises RoboError."""
    try:
        with av.open(str(path)) as c:
            s = c.streams.video[0]
            times = [float(f.time) for f in c.decode(s)]
            rate = s.average_rate or s.guessed_rate
            return {"frames": len(times), "timestamps": np.asarray(times), "width": s.width,
                    "height": s.height, "codec": s.codec_context.name,
                    "fps": float(rate) if rate else None}
    except av.FFmpegError as e:
        raise RoboError(f"{path}: cannot decode the video ({e})") from None


def to_rgb(frame: av.VideoFrame, size: tuple[int, int] | None = None) -> np.ndarray:
    """uint8 HxWx3 RGB of a decoded frame; with `size` (height, width) scaled in the same swscale
    call as the colour conversion (bilinear, area-weighted when shrinking), so a 480x640 frame
    never exists as a full-size RGB array."""
    if size is None or (frame.height, frame.width) == tuple(size):
        return frame.to_ndarray(format="rgb24")
    return frame.reformat(width=int(size[1]), height=int(size[0]), format="rgb24",
                          interpolation="BILINEAR").to_ndarray()


def iter_frames(path: Path, size: tuple[int, int] | None = None):
    """(time in seconds, uint8 HxWx3 RGB, at `size` if given) for every frame, decoded in order."""
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        s.thread_type = "AUTO"
        for f in c.decode(s):
            yield float(f.time), to_rgb(f, size)


def keyframe_positions(path: Path, fps: int) -> np.ndarray:
    """Frame positions (time x fps, rounded) of a file's key frames, from its packets (no decoding)."""
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        tb = float(s.time_base)
        keys = [round(p.pts * tb * fps) for p in c.demux(s) if p.pts is not None and p.is_keyframe]
    return np.unique(np.asarray(keys, np.int64))


class RangeDecoder:
    """Runs of consecutive frames of one file: seek to the key frame at or before the first,
    decode forward. One decoding thread: parallelism comes from several RangeDecoders in
    threads (PyAV releases the GIL while decoding)."""

    def __init__(self, path: Path, fps: int, size: tuple[int, int] | None = None):
        self.path, self.fps, self.size = Path(path), fps, size
        self.container = av.open(str(self.path))
        self.stream = self.container.streams.video[0]
        self.stream.thread_type, self.stream.thread_count = "SLICE", 1

    def frames(self, first: int, last: int):
        """(frame position, image) for positions first..last (inclusive) of the file."""
        tb = self.stream.time_base
        self.container.seek(max(int(first / self.fps / tb), 0), stream=self.stream, backward=True, any_frame=False)
        for f in self.container.decode(self.stream):
            pos = round(float(f.time) * self.fps)
            if pos > last:
                break
            if pos >= first:
                yield pos, to_rgb(f, self.size)

    def close(self) -> None:
        self.container.close()


def decode_all(path: Path, out: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Every frame as uint8 (N, H, W, 3) RGB with its time in seconds; writes into `out` if given."""
    frames: list[np.ndarray] = []
    times: list[float] = []
    with av.open(str(path)) as c:
        s = c.streams.video[0]
        s.thread_type = "AUTO"
        for i, f in enumerate(c.decode(s)):
            img = f.to_ndarray(format="rgb24")
            if out is not None:
                out[i] = img
            else:
                frames.append(img)
            times.append(float(f.time))
    arr = out if out is not None else (np.stack(frames) if frames else np.zeros((0, 0, 0, 3), np.uint8))
    return arr, np.asarray(times)


class FrameReader:
    """Random and sequential access to the frames of one MP4 by timestamp (seek + decode)."""

    def __init__(self, path: Path, fps: int):
        self.path = Path(path)
        self.fps = fps
        self.container = av.open(str(self.path))
        self.stream = self.container.streams.video[0]
        self._iter = None
        self._last: tuple[float, np.ndarray] | None = None

    def _restart(self, t: float) -> None:
        offset = int(t / self.stream.time_base)
        self.container.seek(max(offset, 0), stream=self.stream, backward=True, any_frame=False)
        self._iter = self.container.decode(self.stream)
        self._last = None

    def frame_at(self, t: float, tolerance_s: float = 1e-4) -> np.ndarray:
        """The frame whose time is `t` (seconds in the file); RoboError if none is close."""
        half = 0.5 / self.fps
        if self._iter is None or self._last is None or t < self._last[0] - tolerance_s or t > self._last[0] + 2.0:
            self._restart(t)
        elif abs(self._last[0] - t) <= min(half, max(tolerance_s, 1e-3)):
            return self._last[1]
        for f in self._iter:
            ft = float(f.time)
            if ft < t - half:
                continue
            self._last = (ft, f.to_ndarray(format="rgb24"))
            if abs(ft - t) > half:
                break
            return self._last[1]
        raise RoboError(f"{self.path}: no frame at t={t:.4f}s (the video is shorter than its episodes say)")

    def close(self) -> None:
        self.container.close()

"""The wire format of `robo deploy`: msgpack frames with numpy arrays encoded as openpi's policy
protocol does, so openpi's clients talk to a robo server unchanged. numpy and msgpack only.

An array is a map {b"__ndarray__": True, b"data": <bytes>, b"dtype": "<f4", b"shape": [..]}; a
numpy scalar {b"__npgeneric__": True, b"data": <value>, b"dtype": ...}. Object, void and complex
dtypes are refused both ways: decoding never builds anything but plain arrays and scalars.

Conversation (openpi's): on connect the server sends one metadata frame; then each request is an
observation map and each reply `{"actions": (H, A) float32}`; a text frame is an error,
`error: <code>: <message>` with code bad_frame, bad_request, too_long or internal. robo's
asynchronous extension, offered in the metadata under "robo" and used when a request carries
"robo.timestep": the reply says which timestep its chunk starts at and how long inference took,
and a request may carry "robo.prefix" (actions already queued: real-time chunking). The metadata's
"robo.requires" lists what the robot must send beyond its own sensors (the simulator's object poses,
observation.environment_state, for a policy trained on that oracle); empty for a deployable policy.
"""

from __future__ import annotations

from typing import Any

import msgpack
import numpy as np

PROTOCOL = "robo.async/1"
REFUSED_KINDS = ("V", "O", "c")  # void, object, complex
MAX_FRAME_BYTES = 16 * 2**20  # the default frame-size cap: 2 x 480x640 RGB + state fits


class ProtocolError(ValueError):
    """A frame that does not decode to what the protocol allows, or a request the server refuses.
    `code` is the short word the error frame starts with (`error: <code>: <message>`)."""

    def __init__(self, message: str, code: str = "bad_request"):
        super().__init__(message)
        self.code = code


def _encode(obj: Any) -> Any:
    if isinstance(obj, (np.ndarray, np.generic)) and obj.dtype.kind in REFUSED_KINDS:
        raise ProtocolError(f"dtype {obj.dtype} is not allowed on the wire")
    if isinstance(obj, np.ndarray):
        return {b"__ndarray__": True, b"data": np.ascontiguousarray(obj).tobytes(), b"dtype": obj.dtype.str,
                b"shape": list(obj.shape)}
    if isinstance(obj, np.generic):
        return {b"__npgeneric__": True, b"data": obj.item(), b"dtype": obj.dtype.str}
    return obj


def _decode(obj: dict) -> Any:
    if b"__ndarray__" in obj:
        dtype = _dtype(obj.get(b"dtype"))
        shape = obj.get(b"shape")
        data = obj.get(b"data")
        if not isinstance(data, bytes) or not isinstance(shape, (list, tuple)) or \
                not all(isinstance(n, int) and n >= 0 for n in shape):
            raise ProtocolError("malformed array: needs bytes data and a shape of non-negative ints")
        if int(np.prod(shape, dtype=np.int64)) * dtype.itemsize != len(data):
            raise ProtocolError(f"array of shape {list(shape)} and dtype {dtype} needs "
                                f"{int(np.prod(shape)) * dtype.itemsize} bytes, got {len(data)}")
        return np.frombuffer(data, dtype=dtype).reshape(shape)
    if b"__npgeneric__" in obj:
        return _dtype(obj.get(b"dtype")).type(obj.get(b"data"))
    return obj


def _dtype(spec: Any) -> np.dtype:
    try:
        dtype = np.dtype(spec.decode() if isinstance(spec, bytes) else spec)
    except (TypeError, ValueError) as exc:
        raise ProtocolError(f"unknown dtype {spec!r}") from exc
    if dtype.kind in REFUSED_KINDS or dtype.fields is not None or dtype.subdtype is not None:
        raise ProtocolError(f"dtype {dtype} is not allowed on the wire")
    return dtype


def pack(obj: Any) -> bytes:
    return msgpack.packb(obj, default=_encode, use_bin_type=True)


def unpack(frame: bytes) -> Any:
    """Decode one frame; ProtocolError for anything but msgpack of maps, lists, scalars and arrays."""
    if not isinstance(frame, (bytes, bytearray, memoryview)):
        raise ProtocolError("expected a binary frame", "bad_frame")
    try:
        return msgpack.unpackb(frame, object_hook=_decode, raw=False, strict_map_key=False,
                               max_bin_len=MAX_FRAME_BYTES, max_str_len=2**20, max_array_len=2**20,
                               max_map_len=2**16, max_ext_len=0)
    except ProtocolError:
        raise
    except Exception as exc:  # noqa: BLE001 - msgpack raises many types for bad input
        raise ProtocolError(f"not a msgpack frame ({type(exc).__name__})", "bad_frame") from None

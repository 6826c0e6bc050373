"""The wire format: openpi's msgpack-numpy encoding both ways, nothing else decodes."""

from __future__ import annotations

import msgpack
import numpy as np
import pytest

from robo.deploy import protocol


def test_round_trip_of_arrays_scalars_and_nesting():
    obs = {"observation.state": np.arange(6, dtype=np.float32), "image": np.zeros((96, 96, 3), np.uint8),
           "n": np.int64(7), "nested": {"x": [np.ones((2, 2), np.float64), "text", 3]}, "task": "go left"}
    back = protocol.unpack(protocol.pack(obs))
    state = back["observation.state"]
    assert state.dtype == np.float32 and np.array_equal(state, obs["observation.state"])
    assert back["image"].shape == (96, 96, 3) and back["n"] == 7 and isinstance(back["n"], np.int64)
    assert np.array_equal(back["nested"]["x"][0], np.ones((2, 2))) and back["nested"]["x"][1:] == ["text", 3]


def test_openpis_own_encoding_decodes_and_ours_decodes_in_openpi():
    from openpi_client import msgpack_numpy  # the published client package (installed by setup.sh dev)

    theirs = msgpack_numpy.packb({"observation.state": np.ones(4, np.float32), "prompt": "hi"})
    assert np.array_equal(protocol.unpack(theirs)["observation.state"], np.ones(4, np.float32))
    ours = msgpack_numpy.unpackb(protocol.pack({"actions": np.zeros((15, 2), np.float32)}))
    assert ours["actions"].shape == (15, 2) and ours["actions"].dtype == np.float32


@pytest.mark.parametrize("array", [np.array([object()], dtype=object), np.zeros(2, dtype=complex),
                                   np.zeros(2, dtype=[("a", "<f4"), ("b", "<i4")])])
def test_object_void_and_complex_are_refused_both_ways(array):
    with pytest.raises(protocol.ProtocolError):
        protocol.pack({"x": array})
    crafted = msgpack.packb({b"__ndarray__": True, b"data": b"\0" * 16, b"dtype": array.dtype.str, b"shape": [1]})
    with pytest.raises(protocol.ProtocolError, match="dtype|bytes"):
        protocol.unpack(crafted)


@pytest.mark.parametrize("frame", [
    b"\xc1\xc1\xc1", b"", protocol.pack({"a": np.zeros(100, np.float32)})[:-7],
    msgpack.packb({b"__ndarray__": True, b"data": b"\0" * 10, b"dtype": "<f4", b"shape": [4]}),
    msgpack.packb({b"__ndarray__": True, b"data": b"", b"dtype": "<f4", b"shape": [-1]}),
    msgpack.packb({b"__ndarray__": True, b"data": 5, b"dtype": "<f4", b"shape": [1]}),
    msgpack.packb({b"__ndarray__": True, b"data": b"", b"dtype": "not-a-dtype", b"shape": [0]}),
    msgpack.packb(msgpack.ExtType(1, b"x")),
])
def test_malformed_frames_raise_protocol_errors(frame):
    with pytest.raises(protocol.ProtocolError):
        protocol.unpack(frame)

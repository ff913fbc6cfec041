"""The serialised FMU state of the project's runtime, taken apart and put together again by the
tests: the magic, the header length (``<Q``), the JSON header, the raw arrays, and the SHA-256 of
all that."""

from __future__ import annotations

import hashlib
import json
import struct

import numpy as np

CHECKSUM_SIZE = 32


def split_state(blob: bytes) -> tuple[bytes, dict, list[np.ndarray]]:
    """``(magic, header, arrays)`` of a state blob whose checksum holds."""
    body, checksum = blob[:-CHECKSUM_SIZE], blob[-CHECKSUM_SIZE:]
    assert hashlib.sha256(body).digest() == checksum
    start = body.index(b'{"')
    (size,) = struct.unpack_from("<Q", body, start - 8)
    header = json.loads(body[start:start + size])
    offset, arrays = start + size, []
    for _name, dtype, shape in header["arrays"]:
        n = int(np.prod(shape, dtype=np.int64))
        arrays.append(np.frombuffer(body, dtype=dtype, count=n, offset=offset).reshape(shape))
        offset += n * np.dtype(dtype).itemsize
    assert offset == len(body)
    return body[:start - 8], header, arrays


def state_arrays(blob: bytes) -> dict[str, np.ndarray]:
    """The arrays of a state blob by name."""
    _, header, arrays = split_state(blob)
    return {name: a for (name, *_), a in zip(header["arrays"], arrays)}


def join_state(magic: bytes, header: dict, arrays: list[np.ndarray]) -> bytes:
    """A state blob with a valid checksum: what only the model's own checks can refuse."""
    text = json.dumps(header).encode()
    body = b"".join([magic, struct.pack("<Q", len(text)), text] + [a.tobytes() for a in arrays])
    return body + hashlib.sha256(body).digest()

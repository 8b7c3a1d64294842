"""Publish a message type at high rate as serialized bytes, patching only what changes.

rclpy converts a Python message to its C struct and serializes it on every publish; for a
1 kHz IMU that is several microseconds of Python per sample. A `SerializedTemplate` serializes
the message once and, per publish, writes the few fixed-size fields that change (stamp,
acceleration) at their byte offsets in the CDR buffer; rclpy publishes bytes as they are
(`Publisher.publish(bytes)`). The offsets are found by serializing sentinel values, so they
follow the message definition and the frame_id; a buffer whose CDR encapsulation is not
little-endian is refused at construction (the caller then publishes messages as usual).

The middleware's serializer leaves CDR's alignment padding as whatever the buffer held, so two
runs would publish (and record) the same message as different bytes: `zero_padding` writes it
again with rosbags' serializer, which zeroes the padding, so a bag is the same byte for byte.
"""

from __future__ import annotations

from collections.abc import Sequence
import copy
import functools
import struct
from typing import Any

from rclpy.serialization import deserialize_message, serialize_message

__all__ = ['SerializedTemplate', 'zero_padding']

_CDR_LITTLE_ENDIAN = (b'\x00\x01', b'\x00\x03')  # CDR_LE, PL_CDR_LE (XCDR1)
_SENTINELS = {
    'i': (0x5A3C_1F2E, 0x1A2B_3C4D),
    'I': (0xA5C3_E1F2, 0xB1C2_D3E4),
    'd': (-1.234_567_890_123_456_7e-77, 9.876_543_210_987_654e-66),
}


def _set(message: Any, path: str, value: object) -> None:
    """Set a dotted field; a last part 'name[i]' sets element i of a sequence field."""
    *parents, name = path.split('.')
    target = message
    for parent in parents:
        target = getattr(target, parent)
    if name.endswith(']'):
        name, index = name[:-1].split('[')
        getattr(target, name)[int(index)] = value
    else:
        setattr(target, name, value)


class SerializedTemplate:
    """A message serialized once, with fixed-size fields written in place for each publish."""

    def __init__(self, message: Any, fields: Sequence[tuple[str, str]]) -> None:
        """Serialize `message` and find the byte offset of each field.

        Args:
            message: the template; its other fields are published as they are now.
            fields: (dotted field path, struct code 'i' int32 | 'I' uint32 | 'd' float64).

        Raises:
            ValueError: a field cannot be located uniquely, or the encoding is not CDR LE.
        """
        self._fields = tuple(fields)
        message = copy.deepcopy(message)  # the sentinels never touch the caller's message
        offsets = [
            self._locate(message, index, path, code)
            for index, (path, code) in enumerate(self._fields)
        ]
        self._buffer = bytearray(zero_padding(serialize_message(message), message))
        if bytes(self._buffer[:2]) not in _CDR_LITTLE_ENDIAN:
            raise ValueError(f'not little-endian CDR: {bytes(self._buffer[:4])!r}')
        self._packers = _merged_packers([code for _, code in self._fields], offsets)

    def _locate(self, message: Any, index: int, path: str, code: str) -> int:
        """Byte offset of one field: where two different sentinels show up."""
        found = []
        for sentinel in _SENTINELS[code]:
            value = sentinel if code == 'd' else int(sentinel)
            for other_index, (other, other_code) in enumerate(self._fields):
                if other_index != index:
                    _set(message, other, 0.0 if other_code == 'd' else 0)
            _set(message, path, value)
            data = serialize_message(message)
            packed = struct.pack('<' + code, value)
            offset = data.find(packed)
            if offset < 0 or data.find(packed, offset + 1) >= 0:
                raise ValueError(f'cannot locate {path} in the serialized message')
            found.append(offset)
        if found[0] != found[1]:
            raise ValueError(f'{path} moves with its value: not a fixed-size field')
        return found[0]

    def render(self, values: Sequence[float | int]) -> bytes:
        """The serialized message with `values` in the fields, in their order."""
        if len(values) != len(self._fields):
            raise ValueError(f'{len(self._fields)} values expected, got {len(values)}')
        buffer = self._buffer
        for pack_into, offset, start, stop in self._packers:
            pack_into(buffer, offset, *values[start:stop])
        return bytes(buffer)


def zero_padding(data: bytes, message: Any) -> bytes:
    """`data` (the CDR of `message`) with its alignment padding zeroed; as is if not CDR LE.

    Re-serialized by rosbags (its buffers start zeroed); kept only if it is as long and rclpy
    reads back the same message, else `data` is returned unchanged.
    """
    if bytes(data[:2]) not in _CDR_LITTLE_ENDIAN:
        return data
    cls = type(message)
    type_name = f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'
    store = _typestore()
    try:
        clean = bytes(store.serialize_cdr(store.deserialize_cdr(data, type_name), type_name))
    except Exception:  # a type rosbags does not know: the bytes as the middleware wrote them
        return data
    if len(clean) != len(data) or deserialize_message(clean, cls) != message:
        return data
    return clean


@functools.cache
def _typestore() -> Any:
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_JAZZY)


def _merged_packers(
    codes: Sequence[str], offsets: Sequence[int]
) -> tuple[tuple[Any, int, int, int], ...]:
    """(pack_into, offset, first, end) per run of fields that follow each other in the buffer.

    A stamp's sec and nanosec, or a vector's x, y, z, are then written by one pack_into.
    """
    runs: list[list[Any]] = []  # [format, offset, first, end, next free byte]
    for index, (code, offset) in enumerate(zip(codes, offsets, strict=True)):
        if runs and runs[-1][4] == offset and runs[-1][3] == index:
            run = runs[-1]
            run[0] += code
            run[3] = index + 1
        else:
            run = ['<' + code, offset, index, index + 1, offset]
            runs.append(run)
        run[4] = offset + struct.calcsize('<' + code)
    return tuple(
        (struct.Struct(fmt).pack_into, offset, first, end) for fmt, offset, first, end, _ in runs
    )

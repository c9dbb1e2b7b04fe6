"""The CDR bytes of the two messages every step carries, read and written with numpy.

Every player takes every /world/state and sends a Command; the world takes every Command.
Measured on the bare lock-step graph of 100 players in one process (ros/floor.py): with
rclpy's message conversion (Python message objects built and read field by field) a step
cost about 8 ms of CPU; with raw subscriptions and these codecs about 3 ms. rosbags' CDR
(de)serializer, which the bags are written with, costs more than rclpy's own here. So the hot
topics are subscribed with ``raw=True`` and published as bytes, through a `Codec` made from
the generated message class itself (its field list and types), so that it cannot drift from
the .msg file; tests check it against rclpy's serialization both ways.

Covered: XCDR1 little endian (what rmw_fastrtps and rmw_cyclonedds send on x86 and ARM),
fields of basic types, strings, unbounded sequences of basic types and nested messages of
those. A codec for any other field type is refused when it is made.
"""

from __future__ import annotations

import importlib
import operator
import re
import struct
from collections import namedtuple

import numpy as np

__all__ = ['Codec']

_ENCAPSULATION = b'\x00\x01\x00\x00'  # CDR, little endian, no options
_BASIC = {
    'boolean': '?',
    'octet': 'B',
    'byte': 'B',
    'char': 'B',
    'uint8': 'B',
    'int8': 'b',
    'uint16': 'H',
    'int16': 'h',
    'uint32': 'I',
    'int32': 'i',
    'uint64': 'Q',
    'int64': 'q',
    'float': 'f',
    'double': 'd',
}
_SEQUENCE = re.compile(r'^sequence<(\w+)>$')
_COUNT = struct.Struct('<I')


def _message_class(type_name: str):
    package, name = type_name.split('/')
    return getattr(importlib.import_module(f'{package}.msg'), name)


class _Run:
    """Consecutive fields of basic types: one struct call, its padding laid out for each of
    the 8 positions (mod 8) the run can start at."""

    def __init__(self):
        self.names, self.codes = [], []
        self._structs = {}
        self._getter = None

    def values_of(self, values: dict) -> tuple:
        """The run's values in a dict, in order (one C call)."""
        if self._getter is None:
            getter = operator.itemgetter(*self.names)
            self._getter = getter if len(self.names) > 1 else lambda d: (getter(d),)
        return self._getter(values)

    def at(self, pos: int) -> struct.Struct:
        key = pos % 8
        layout = self._structs.get(key)
        if layout is None:
            fmt, offset = '<', pos
            for code in self.codes:
                size = struct.calcsize(code)
                fmt += 'x' * (-offset % size) + code
                offset += -offset % size + size
            layout = self._structs[key] = struct.Struct(fmt)
        return layout


class _Plan(list):
    """[(kind, name, detail)] in the order of the CDR stream (a run of basic fields is one entry,
    kind 'run', name None), and the record types decode returns, by the sequences it skips."""

    def __init__(self, entries):
        super().__init__(entries)
        self._records = {}

    def record(self, skip):
        """The namedtuple of the fields decode reads when it skips the sequences named in skip."""
        record = self._records.get(skip)
        if record is None:
            names = []
            for kind, name, detail in self:
                if kind == 'run':
                    names += detail.names
                elif kind != 'sequence' or name not in skip:
                    names.append(name)
            record = self._records[skip] = namedtuple('Fields', names)._make
        return record


def _plan(msg_class) -> _Plan:
    entries = []
    for name, type_name in msg_class.get_fields_and_field_types().items():
        sequence = _SEQUENCE.match(type_name)
        if type_name in _BASIC:
            if not entries or entries[-1][0] != 'run':
                entries.append(('run', None, _Run()))
            entries[-1][2].names.append(name)
            entries[-1][2].codes.append(_BASIC[type_name])
        elif sequence and sequence.group(1) in _BASIC:
            entries.append(('sequence', name, np.dtype('<' + _BASIC[sequence.group(1)])))
        elif type_name == 'string':
            entries.append(('string', name, None))
        elif '/' in type_name and '<' not in type_name and '[' not in type_name:
            entries.append(('nested', name, _plan(_message_class(type_name))))
        else:
            raise TypeError(
                f'{msg_class.__name__}.{name}: field type {type_name!r} is not covered by the '
                f'CDR codec'
            )
    return _Plan(entries)


def _decode(plan, buf, pos: int, skip=frozenset()):
    """(the fields as plan.record(skip), position after them); positions count from the end of
    the 4-byte encapsulation header, as CDR alignment does. Sequences named in skip are checked
    to fit in buf, not read."""
    values = []
    for kind, name, detail in plan:
        if kind == 'run':
            layout = detail.at(pos)
            values += layout.unpack_from(buf, 4 + pos)
            pos += layout.size
        elif kind == 'sequence':
            pos += -pos % 4
            (count,) = _COUNT.unpack_from(buf, 4 + pos)
            pos += 4
            if count:
                pos += -pos % detail.itemsize
                if name not in skip:
                    values.append(np.frombuffer(buf, detail, count, 4 + pos))
                elif len(buf) < 4 + pos + count * detail.itemsize:
                    raise ValueError(f'sequence {name} runs past the end')
                pos += count * detail.itemsize
            elif name not in skip:
                values.append(np.empty(0, detail))
        elif kind == 'string':
            pos += -pos % 4
            (size,) = _COUNT.unpack_from(buf, 4 + pos)
            pos += 4
            if size == 0 or len(buf) < 4 + pos + size:
                raise ValueError('a string runs past the end')
            values.append(bytes(buf[4 + pos : 4 + pos + size - 1]).decode())
            pos += size
        else:
            value, pos = _decode(detail, buf, pos, skip)
            values.append(value)
    return plan.record(skip)(values), pos


_SEQUENCE_HEADS = {}


def _sequence_head(pos: int, itemsize: int) -> struct.Struct:
    """A sequence's count at pos: the padding to 4, the count and the padding to its items'
    alignment, as one struct."""
    key = (pos % 8, itemsize)
    head = _SEQUENCE_HEADS.get(key)
    if head is None:
        before = -pos % 4
        after = -(pos + before + 4) % itemsize
        head = _SEQUENCE_HEADS[key] = struct.Struct(f'<{before}xI{after}x')
    return head


#: An empty sequence at pos (mod 4): the padding to 4 and a count of 0.
_EMPTY_SEQUENCES = tuple(bytes(-pos % 4) + _COUNT.pack(0) for pos in range(4))


def _encode(plan, values, out: bytearray) -> None:
    is_dict = isinstance(values, dict)
    get = values.get if is_dict else values.__getattribute__
    for kind, name, detail in plan:
        pos = len(out) - 4
        if kind == 'run':
            row = detail.values_of(values) if is_dict else [get(n) for n in detail.names]
            out += detail.at(pos).pack(*row)
        elif kind == 'sequence':
            value = get(name)
            if len(value) == 0:  # most Commands carry no pair: skip numpy (3 of 5.7 us)
                out += _EMPTY_SEQUENCES[pos % 4]
                continue
            array = np.asarray(value, detail)
            out += _sequence_head(pos, detail.itemsize).pack(len(array))
            out += array.tobytes()
        elif kind == 'string':
            data = get(name).encode() + b'\x00'
            out += bytes(-pos % 4)
            out += _COUNT.pack(len(data))
            out += data
        else:
            _encode(detail, get(name), out)


class Codec:
    """CDR bytes of one message type <-> its fields.

    `decode(data, skip=frozenset())`: the fields as a namedtuple (nested messages as namedtuples,
    sequences as read-only numpy arrays viewing data); ValueError for bytes that are not this
    message. The sequence fields named in skip are checked, not read (the namedtuple has none of
    them): a reader that needs only the rest saves an array each. (A namedtuple rather than a
    namespace: a Command is read in half the time.)
    `encode(values)`: the bytes of a message whose fields are given by a dict or read as
    attributes of an object (a message of this type, for instance).
    """

    def __init__(self, msg_class):
        self.msg_class = msg_class
        self.type_name = msg_class.__name__
        self._plan = _plan(msg_class)

    def decode(self, data, skip=frozenset()):
        buf = data if isinstance(data, bytes) else memoryview(data)
        if bytes(buf[:4]) != _ENCAPSULATION:
            raise ValueError(
                f'{self.type_name}: not little-endian CDR (header {bytes(buf[:4]).hex()})'
            )
        try:
            values, _ = _decode(self._plan, buf, 0, skip)
        except (struct.error, ValueError) as exc:
            raise ValueError(
                f'{self.type_name}: {len(buf)} bytes are not one of these messages ({exc})'
            ) from None
        return values

    def encode(self, values) -> bytes:
        out = bytearray(_ENCAPSULATION)
        _encode(self._plan, values, out)
        return bytes(out)

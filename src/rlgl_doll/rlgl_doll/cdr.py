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
from types import SimpleNamespace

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


def _plan(msg_class) -> list:
    """[(kind, name, detail)] in the order of the CDR stream; a run of basic fields is one
    entry (kind 'run', name None)."""
    plan = []
    for name, type_name in msg_class.get_fields_and_field_types().items():
        sequence = _SEQUENCE.match(type_name)
        if type_name in _BASIC:
            if not plan or plan[-1][0] != 'run':
                plan.append(('run', None, _Run()))
            plan[-1][2].names.append(name)
            plan[-1][2].codes.append(_BASIC[type_name])
        elif sequence and sequence.group(1) in _BASIC:
            plan.append(('sequence', name, np.dtype('<' + _BASIC[sequence.group(1)])))
        elif type_name == 'string':
            plan.append(('string', name, None))
        elif '/' in type_name and '<' not in type_name and '[' not in type_name:
            plan.append(('nested', name, _plan(_message_class(type_name))))
        else:
            raise TypeError(
                f'{msg_class.__name__}.{name}: field type {type_name!r} is not covered by the '
                f'CDR codec'
            )
    return plan


def _decode(plan, buf, pos: int, skip=frozenset()):
    """(namespace of the fields, position after them); positions count from the end of the
    4-byte encapsulation header, as CDR alignment does. Sequences named in skip are checked to
    fit in buf, not read."""
    values = {}
    for kind, name, detail in plan:
        if kind == 'run':
            layout = detail.at(pos)
            values.update(zip(detail.names, layout.unpack_from(buf, 4 + pos)))
            pos += layout.size
        elif kind == 'sequence':
            pos += -pos % 4
            (count,) = _COUNT.unpack_from(buf, 4 + pos)
            pos += 4
            if count:
                pos += -pos % detail.itemsize
                if name not in skip:
                    values[name] = np.frombuffer(buf, detail, count, 4 + pos)
                elif len(buf) < 4 + pos + count * detail.itemsize:
                    raise ValueError(f'sequence {name} runs past the end')
                pos += count * detail.itemsize
            elif name not in skip:
                values[name] = np.empty(0, detail)
        elif kind == 'string':
            pos += -pos % 4
            (size,) = _COUNT.unpack_from(buf, 4 + pos)
            pos += 4
            if size == 0 or len(buf) < 4 + pos + size:
                raise ValueError('a string runs past the end')
            values[name] = bytes(buf[4 + pos : 4 + pos + size - 1]).decode()
            pos += size
        else:
            values[name], pos = _decode(detail, buf, pos, skip)
    return SimpleNamespace(**values), pos


def _encode(plan, values, out: bytearray) -> None:
    is_dict = isinstance(values, dict)
    get = values.get if is_dict else values.__getattribute__
    for kind, name, detail in plan:
        pos = len(out) - 4
        if kind == 'run':
            row = detail.values_of(values) if is_dict else [get(n) for n in detail.names]
            out += detail.at(pos).pack(*row)
        elif kind == 'sequence':
            array = np.asarray(get(name), detail)
            out += bytes(-pos % 4)
            out += _COUNT.pack(len(array))
            if len(array):
                out += bytes(-(pos + -pos % 4 + 4) % detail.itemsize)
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

    `decode(data, skip=())`: the fields as attributes of a namespace (nested messages as
    namespaces, sequences as read-only numpy arrays viewing data); ValueError for bytes that are
    not this message. The sequence fields named in skip are checked, not read (the namespace
    has none of them): a reader that needs only the rest saves an array each.
    `encode(values)`: the bytes of a message whose fields are given by a dict or read as
    attributes of an object (a message of this type, for instance).
    """

    def __init__(self, msg_class):
        self.msg_class = msg_class
        self.type_name = msg_class.__name__
        self._plan = _plan(msg_class)

    def decode(self, data, skip=frozenset()) -> SimpleNamespace:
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

"""Scenarios as YAML: reading (from text or from a file: two functions) and writing.

A scenario document is a mapping of Scenario's field names; every key left out keeps its
default (the paper's value). Reading converts YAML's lists and strings into the Scenario's
types; validating is Scenario's own, once, when it is made. Every error is a ValueError that
names the key (and the file, for a file).
"""

from __future__ import annotations

import contextlib
import os
import stat
from dataclasses import fields
from pathlib import Path
from typing import Any

import yaml

from rlgl_doll.schedule import Schedule
from rlgl_doll.values import shown
from rlgl_player.params import MAX_ROBOTS

from .scenario import Scenario, field_for

__all__ = [
    'scenario_to_dict',
    'scenario_from_dict',
    'scenario_from_text',
    'scenario_from_file',
    'scenario_to_yaml',
    'load_scenario',
]

_RANGES = ('speed_limit_range', 'accel_limit_range', 'eta_range')


def scenario_to_dict(scenario: Scenario) -> dict:
    d = {}
    for f in fields(scenario):
        value = getattr(scenario, f.name)
        if f.name == 'schedule':
            value = value.to_dict()
        elif f.name == 'start_positions' and value is not None:
            value = [[float(x), float(y)] for x, y in value]
        elif f.name == 'overrides':
            value = {int(k): dict(v) for k, v in value.items()}
        elif isinstance(value, tuple):
            value = list(value)
        d[f.name] = value
    return d


def scenario_from_dict(d: Any) -> Scenario:
    if d is None:
        d = {}
    if not isinstance(d, dict):
        raise ValueError(f'scenario: expected a mapping, got {type(d).__name__}')
    known = {f.name for f in fields(Scenario)}
    unknown = sorted(shown(k).strip("'") for k in set(d) - known)
    if unknown:
        raise ValueError(f'scenario: unknown key(s) {unknown}')
    kw = dict(d)
    n = kw.get('n_robots', 22)
    number = isinstance(n, (int, float)) and not isinstance(n, bool)
    if number and 1 <= n <= MAX_ROBOTS and float(n).is_integer():
        # the field grows with the game (30.0 robots are 30) where the document leaves it out
        # (any other n_robots is refused by name when the Scenario checks it)
        width = kw.get('width')
        number = isinstance(width, (int, float)) and not isinstance(width, bool)
        width = width if number and abs(width) < 2**53 else None  # else refused by its name
        kw = {**field_for(int(n), width), **kw}
    if 'schedule' in kw:
        kw['schedule'] = Schedule.from_dict(kw['schedule'])
    for name in _RANGES:
        if isinstance(kw.get(name), list):
            kw[name] = tuple(kw[name])
    if isinstance(kw.get('start_positions'), list):
        kw['start_positions'] = tuple(
            tuple(p) if isinstance(p, list) else p for p in kw['start_positions']
        )
    if isinstance(kw.get('overrides'), dict):
        kw['overrides'] = {
            rid: dict(values) if isinstance(values, dict) else values
            for rid, values in kw['overrides'].items()
        }
    return Scenario(**kw)


#: The longest scenario document read (characters): a scenario is a few kB, 1000 robots' start
#: positions and overrides some 100 kB; a larger file is a mistake, read whole into memory.
MAX_TEXT = 1_000_000


class _Loader(yaml.SafeLoader):
    """yaml.safe_load's loader, refusing a mapping that gives one key twice: PyYAML would keep
    the last one without a word (two `seed:` lines, an override written twice)."""

    def construct_mapping(self, node, deep=False):
        seen = set()
        for key_node, _ in node.value if isinstance(node, yaml.MappingNode) else ():
            if key_node.tag == 'tag:yaml.org,2002:merge':
                continue  # `<<:` merges, whose keys the mapping's own may override
            key = self.construct_object(key_node, deep=True)
            with contextlib.suppress(TypeError):  # unhashable: refused as such by PyYAML
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        'while reading a mapping',
                        node.start_mark,
                        f'found the key {shown(key)} twice',
                        key_node.start_mark,
                    )
                seen.add(key)
        return super().construct_mapping(node, deep=deep)


def _parse(text: str):
    """The YAML document of a scenario's text."""
    if len(text) > MAX_TEXT:
        raise ValueError(f'{len(text)} characters: longer than any scenario ({MAX_TEXT})')
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (_Loader is a SafeLoader)
    except yaml.YAMLError as exc:
        raise ValueError(f'not valid YAML ({exc})') from None
    except RecursionError:  # PyYAML's composer recurses once per nesting level
        raise ValueError('not valid YAML (nested too deeply)') from None
    except ValueError as exc:  # e.g. an integer of more than 4300 digits
        raise ValueError(f'not valid YAML ({exc})') from None


def scenario_from_text(text: str) -> Scenario:
    return scenario_from_dict(_parse(text))


def _document(path: Path | str):
    """The YAML document of a scenario file; errors name the file. Only a regular file is read
    (a FIFO or /dev/zero would never end), and only one no longer than MAX_TEXT."""
    try:
        # O_NONBLOCK: opening a FIFO does not wait for a writer (no effect on a regular file).
        with os.fdopen(os.open(path, os.O_RDONLY | os.O_NONBLOCK), 'rb') as stream:
            if not stat.S_ISREG(os.fstat(stream.fileno()).st_mode):
                raise ValueError(f'scenario file {path}: not a regular file')
            data = stream.read(4 * MAX_TEXT + 1)  # UTF-8: at most 4 bytes a character
    except OSError as exc:
        raise ValueError(f'scenario file {path}: {exc.strerror or exc}') from None
    try:
        text = data.decode('utf-8')
    except UnicodeDecodeError:
        raise ValueError(f'scenario file {path}: not a text file (not UTF-8)') from None
    try:
        return _parse(text)
    except ValueError as exc:
        raise ValueError(f'scenario file {path}: {exc}') from None


def scenario_from_file(path: Path | str) -> Scenario:
    """The scenario of a YAML file; errors name the file."""
    document = _document(path)
    try:
        return scenario_from_dict(document)
    except ValueError as exc:
        raise ValueError(f'scenario file {path}: {exc}') from None


def scenario_to_yaml(scenario: Scenario, path: Path | str | None = None) -> str:
    text = yaml.safe_dump(scenario_to_dict(scenario), sort_keys=False)
    if path is not None:
        Path(path).write_text(text, encoding='utf-8')
    return text


def load_scenario(path=None, seed=None, robots=None, duration=None, barrier=None) -> Scenario:
    """The scenario of a YAML file (default: the paper's), with command-line overrides (seed,
    number of robots, duration, barrier family); with --robots the field follows
    ``scenario.field_for`` unless the file sets it."""
    document = {} if path is None else _document(path)
    if document is None:  # an empty file: every key its default
        document = {}
    changes = {
        name: value
        for name, value in (
            ('seed', seed),
            ('n_robots', robots),
            ('duration', duration),
            ('barrier', barrier),
        )
        if value is not None
    }
    if isinstance(document, dict):
        document = {**document, **changes}
    try:
        return scenario_from_dict(document)
    except ValueError as exc:
        raise ValueError(
            f'scenario file {path}: {exc}' if path is not None else str(exc)
        ) from None

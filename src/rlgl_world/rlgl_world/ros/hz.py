"""The rate of a topic as `ros2 topic hz` reports it, from message arrival times (pure).

    meter = RateMeter(window=10000)
    meter.add(time.monotonic())  # per message
    print(format_rate(meter.rate()))

Over the last `window` intervals: the average rate 1 / mean interval, and the smallest,
largest and standard deviation of the intervals. Arrival times are wall-clock: a game
faster than real time shows its topics faster than their simulation-time rate, as
`ros2 topic hz` does without --use-sim-time.
"""

from __future__ import annotations

import collections
import math
from typing import NamedTuple


class Rate(NamedTuple):
    average: float  # Hz
    min: float  # s
    max: float  # s
    std_dev: float  # s
    window: int  # intervals


#: The most intervals a rate is computed over (each is kept, and a report sums them all).
MAX_WINDOW = 10_000_000


class RateMeter:
    def __init__(self, window: int = 10000):
        if not 1 <= window <= MAX_WINDOW:
            raise ValueError(f'--window {window}: must be between 1 and {MAX_WINDOW}')
        self._times = collections.deque(maxlen=window + 1)

    def add(self, t: float) -> None:
        self._times.append(t)

    def rate(self) -> Rate | None:
        """None until two messages arrived."""
        if len(self._times) < 2:
            return None
        times = list(self._times)
        intervals = [b - a for a, b in zip(times, times[1:])]
        mean = sum(intervals) / len(intervals)
        std = math.sqrt(sum((d - mean) ** 2 for d in intervals) / len(intervals))
        return Rate(
            1.0 / mean if mean > 0 else math.inf,
            min(intervals),
            max(intervals),
            std,
            len(intervals),
        )


def format_rate(rate: Rate) -> str:
    return (
        f'average rate: {rate.average:.3f}\n'
        f'\tmin: {rate.min:.3f}s max: {rate.max:.3f}s std dev: {rate.std_dev:.5f}s '
        f'window: {rate.window}'
    )

"""Serving an executor's callbacks in its own loop, a period at a time.

    spinner = Spinner(executor, node, period=0.1)
    while not done:
        spinner.spin()  # callbacks for about one period, or until spinner.wake()
        ...  # checks between periods (signals, recorder, worker processes)

EventsExecutor.spin_once returns to Python after every callback: in a game of 22 robots in one
process that loop cost about a quarter of the speed (rtf 3.2 against 4.1, measured side by
side). spin_until_future_complete stays in the executor's C++ loop until its future is done; it
ignores its own timeout while callbacks keep coming, so a steady timer completes the future
every period. (Given no timeout at all, rclpy 7.1's EventsExecutor never fires the timer: one
is always given.)
"""

from __future__ import annotations

from rclpy.clock import Clock, ClockType
from rclpy.task import Future


class Spinner:
    def __init__(self, executor, node, period: float = 0.1):
        """executor: the one to spin; node: one of its nodes, which gets the period's timer."""
        self._executor = executor
        self._period = period
        self._future = Future()
        self._timer = node.create_timer(
            period, self.wake, clock=Clock(clock_type=ClockType.STEADY_TIME)
        )

    def wake(self) -> None:
        """End the current spin() now (after the callback that calls it)."""
        if not self._future.done():
            self._future.set_result(None)

    def spin(self) -> None:
        """Serve callbacks until the period's timer or a callback calls wake()."""
        self._future = Future()
        self._executor.spin_until_future_complete(self._future, timeout_sec=self._period)

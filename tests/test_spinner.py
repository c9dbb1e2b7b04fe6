"""Spinner serves callbacks in the executor's own loop and hands control back every period,
also while callbacks keep coming (or a spin loop could not see a signal, a dead worker or the
recorder's failure), and at once when a callback calls wake()."""

import subprocess
import sys
import textwrap

# In a process of its own, spinning in its main thread as the game's processes do: without a
# timeout given, spin_until_future_complete served no timer there (in another thread it did).
SPINNING = textwrap.dedent("""
    import time
    import rclpy
    from rclpy.context import Context
    from rclpy.experimental import EventsExecutor
    from rlgl_world.ros.spinner import Spinner

    context = Context()
    rclpy.init(context=context)
    executor = EventsExecutor(context=context)
    node = rclpy.create_node('spinner_test', context=context, start_parameter_services=False)
    executor.add_node(node)
    spinner = Spinner(executor, node, period=0.05)
    busy = []
    node.create_timer(0.0005, lambda: busy.append(time.monotonic()))  # never idle
    returns, start = [], time.monotonic()
    while time.monotonic() - start < 1.0:
        spinner.spin()
        returns.append(time.monotonic())
    gaps = [b - a for a, b in zip([start, *returns], returns)]
    assert len(busy) > 200, f'the busy timer was served {len(busy)} times'
    assert len(returns) >= 5 and max(gaps) < 0.5, gaps

    woken = []

    def wake_on_tenth():
        woken.append(time.monotonic())
        if len(woken) == 10:
            waker.wake()

    waker = Spinner(executor, node, period=10.0)  # only wake() ends its spin early
    node.create_timer(0.001, wake_on_tenth)
    t0 = time.monotonic()
    waker.spin()
    assert len(woken) >= 10 and time.monotonic() - t0 < 5.0, (len(woken), time.monotonic() - t0)
    print('SPUN', len(returns), flush=True)
""")


def test_spin_returns_every_period_while_callbacks_keep_coming_and_on_wake():
    result = subprocess.run(
        [sys.executable, '-c', SPINNING], capture_output=True, text=True, timeout=60
    )
    assert result.returncode == 0 and 'SPUN' in result.stdout, result.stderr

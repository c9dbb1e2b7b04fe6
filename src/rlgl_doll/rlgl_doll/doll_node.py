"""The doll node: announces the schedule once (latched) and the light at every change.

It follows simulation time: every /clock message is looked up in the schedule, and a
new Light goes out on /doll/light when the phase or colour changes. The light's stamp is
the schedule time at which it took effect, so the recorded bag shows which light held
at every step.
"""

import math

from builtin_interfaces.msg import Time
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from rlgl_doll import topics
from rlgl_doll.cdr import Codec
from rlgl_doll.entry import run_node, startup_parameter
from rlgl_doll.qos import qos
from rlgl_doll.schedule import Schedule
from rlgl_msgs.msg import Light
from rlgl_msgs.msg import Schedule as ScheduleMsg

PAPER = Schedule.paper()
CLOCK_CODEC = Codec(Clock)


def stamp_of(seconds: float) -> Time:
    """builtin_interfaces/Time of a simulation time in seconds (>= 0), as rclpy.time.Time's
    to_msg() gives it, in a quarter of the time (the world stamps two messages a step)."""
    sec, nanosec = divmod(round(seconds * 1e9), 1_000_000_000)
    return Time(sec=sec, nanosec=nanosec)


def light_message(schedule: Schedule, t: float) -> Light:
    phase = schedule.phase_at(t)
    light = Light(
        state=Light.GREEN if phase.green else Light.RED,
        phase=phase.k,
        phase_start=phase.start,
        next_change=phase.next_change,
    )
    light.header.stamp = stamp_of(phase.start)
    return light


def schedule_message(schedule: Schedule) -> ScheduleMsg:
    return ScheduleMsg(green_times=list(schedule.green), red_times=list(schedule.red))


def schedule_from_message(msg: ScheduleMsg) -> Schedule:
    return Schedule(green=tuple(msg.green_times), red=tuple(msg.red_times))


class DollNode(Node):
    def __init__(self, **kwargs):
        super().__init__('doll', **kwargs)
        green = startup_parameter(self, 'green_times', list(PAPER.green))
        red = startup_parameter(self, 'red_times', list(PAPER.red))
        self.schedule = Schedule(green=tuple(green), red=tuple(red))
        self._light_pub = self.create_publisher(Light, topics.LIGHT.name, qos(topics.LIGHT))
        schedule_pub = self.create_publisher(
            ScheduleMsg, topics.SCHEDULE.name, qos(topics.SCHEDULE)
        )
        schedule_pub.publish(schedule_message(self.schedule))
        self.last = None  # (phase, Light.state) of the light announced last
        self.published = 0  # lights announced
        # Reliable, so that no phase change can be skipped by a lost clock tick. Raw: a /clock
        # comes every step, and only its stamp is read.
        self.create_subscription(
            Clock, topics.CLOCK.name, self._on_clock, qos(topics.CLOCK), raw=True
        )
        # The light in force at the start, latched: step 0 must not depend on the first
        # /clock reaching the doll.
        self._announce(0.0)

    def _on_clock(self, data: bytes) -> None:
        stamp = CLOCK_CODEC.decode(data).clock
        self._announce(stamp.sec + stamp.nanosec * 1e-9)

    def _announce(self, t: float) -> None:
        phase = self.schedule.phase_at(t)
        key = (phase.k, Light.GREEN if phase.green else Light.RED)
        if key != self.last:
            self.last = key
            light = light_message(self.schedule, t)
            self._light_pub.publish(light)
            self.published += 1
            colour = 'GREEN' if light.state == Light.GREEN else 'RED'
            until = (
                'forever' if math.isinf(light.next_change) else f'until {light.next_change:g} s'
            )
            self.get_logger().debug(f't = {t:.3f} s: {colour} light, phase {light.phase}, {until}')


def main(args=None):
    return run_node(DollNode, args)

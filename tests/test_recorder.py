"""BagRecorder writes a rosbag2 v9 MCAP bag that rosbags and the mcap tools both read back "
"exactly."""

import math
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from process_tree import alive
from rclpy.serialization import serialize_message
from ros_support import RosSession, reliable
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore
from rosgraph_msgs.msg import Clock
from std_msgs.msg import String

from rlgl_doll.qos import qos
from rlgl_doll.topics import Topic
from rlgl_msgs import msg as rlgl_msg
from rlgl_world.offline import bag_types
from rlgl_world.ros.recorder import BagRecorder, stamp_ns, starts_with_time

TOPICS = [
    Topic('/doll/light', 'rlgl_msgs/msg/Light', latched=True, depth=1),
    Topic('/doll/schedule', 'rlgl_msgs/msg/Schedule', latched=True, depth=1),
    Topic('/world/state', 'rlgl_msgs/msg/WorldState', latched=False, depth=10),
    Topic('/player_01/cmd', 'rlgl_msgs/msg/Command', latched=False, depth=10),
    Topic('/clock', 'rosgraph_msgs/msg/Clock', latched=False, depth=10),
    Topic('/rlgl/log', 'std_msgs/msg/String', latched=False, depth=10),
]
CLASSES = {
    '/doll/light': rlgl_msg.Light,
    '/doll/schedule': rlgl_msg.Schedule,
    '/world/state': rlgl_msg.WorldState,
    '/player_01/cmd': rlgl_msg.Command,
    '/clock': Clock,
    '/rlgl/log': String,
}


def stamped(message, sec, nanosec):
    stamp = message.clock if isinstance(message, Clock) else message.header.stamp
    stamp.sec, stamp.nanosec = sec, nanosec
    return message


def world_state(step):
    state = rlgl_msg.WorldState(
        step=step,
        id=[0, 1, 2],
        x=[float(step)] * 3,
        y=[0.0, -1.5, -3.0],
        vx=[0.0] * 3,
        vy=[0.0] * 3,
        status=[rlgl_msg.WorldState.PLAYING] * 3,
        accel_limit=[0.3] * 3,
        speed_limit=[1.5] * 3,
        radius=[0.1, 1.1, 2.1],
    )
    return stamped(state, step // 10, (step % 10) * 100_000_000)


def command(step):
    """A Command (no header: the recorder stamps it with the latest stamp it saw)."""
    cmd = rlgl_msg.Command(id=1, step=step, time=0.1 * step, light=rlgl_msg.Light.GREEN, phase=1)
    cmd.ux, cmd.h2_min, cmd.h4_min = 0.5 * step, math.inf, 2.0
    cmd.pair_ids.extend([2, 3])
    cmd.pair_h.extend([0.25, 4.0])
    cmd.pair_is_obstacle = [False, True]
    return cmd


def ns(message):
    stamp = message.clock if isinstance(message, Clock) else message.header.stamp
    return stamp.sec * 1_000_000_000 + stamp.nanosec


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    """One recording shared by the read-back tests: {'path', 'sent': {topic: [(message, ns)]},
    'counts'}."""
    session = RosSession()
    try:
        pub_node, rec_node = session.node('recorder_test_pub'), session.node('recorder_test_rec')
        publishers = {
            spec.name: pub_node.create_publisher(CLASSES[spec.name], spec.name, qos(spec))
            for spec in TOPICS
        }
        sent = {spec.name: [] for spec in TOPICS}

        def publish(topic, message, expected_ns):
            publishers[topic].publish(message)
            sent[topic].append((message, expected_ns))

        # The latched ones are published before the recorder exists: it must still get them.
        light = stamped(
            rlgl_msg.Light(
                state=rlgl_msg.Light.GREEN, phase=1, phase_start=0.05, next_change=math.inf
            ),
            0,
            50_000_000,
        )
        schedule = stamped(rlgl_msg.Schedule(), 0, 0)
        schedule.green_times.extend([0.0, 5.0, 11.0])
        schedule.red_times.extend([3.0, 8.0, math.inf])
        publish('/doll/light', light, ns(light))
        publish('/doll/schedule', schedule, ns(schedule))

        path = tmp_path_factory.mktemp('rec') / 'game'
        tapped = []
        recorder = BagRecorder(rec_node, path, TOPICS, tap=lambda *message: tapped.append(message))
        assert session.spin_until(
            lambda: all(p.get_subscription_count() > 0 for p in publishers.values())
        )
        assert session.spin_until(
            lambda: recorder.counts['/doll/light'] and recorder.counts['/doll/schedule']
        )

        def publish_and_wait(topic, message, expected_ns):
            publish(topic, message, expected_ns)
            assert session.spin_until(lambda: recorder.counts[topic] == len(sent[topic])), topic

        latest = ns(light)  # the largest stamp seen so far
        publish_and_wait('/rlgl/log', String(data='before any state'), latest)
        for step in (1, 2, 3, 25):
            clock = stamped(Clock(), step // 10, (step % 10) * 100_000_000)
            publish_and_wait('/clock', clock, ns(clock))
            state = world_state(step)
            publish_and_wait('/world/state', state, ns(state))
            publish_and_wait('/player_01/cmd', command(step), ns(state))
        latest = max(latest, ns(world_state(25)))
        publish_and_wait('/rlgl/log', String(data='after step 25'), latest)
        recorder.close()
        recorder.close()  # idempotent
        yield {'path': path, 'sent': sent, 'counts': recorder.counts, 'tapped': tapped}
    finally:
        session.close()


def expected_counts(recorded):
    return {topic: len(messages) for topic, messages in recorded['sent'].items()}


def test_counts_after_close(recorded):
    assert recorded['counts'] == expected_counts(recorded)
    assert recorded['counts']['/world/state'] == 4


def assert_same(decoded, sent, path=''):
    """Every field of the rclpy message `sent` equals the decoded (rosbags or mcap_ros2) one."""
    for name in sent.get_fields_and_field_types():
        want, got = getattr(sent, name), getattr(decoded, name)
        if hasattr(want, 'get_fields_and_field_types'):
            assert_same(got, want, f'{path}{name}.')
        elif (
            isinstance(want, (list, tuple))
            and want
            and hasattr(want[0], 'get_fields_and_field_types')
        ):
            assert len(got) == len(want), f'{path}{name}'
            for g, w in zip(got, want):
                assert_same(g, w, f'{path}{name}[].')
        elif isinstance(want, (str, bool, int, float)):
            assert got == want, f'{path}{name}: {got!r} != {want!r}'
        else:  # array.array, numpy arrays, lists of numbers
            assert list(got) == list(want), f'{path}{name}: {list(got)!r} != {list(want)!r}'


def test_the_tap_gets_every_message_as_written(recorded):
    written = [
        (raw.topic, raw.data, raw.timestamp)
        for raw in bag_types.iter_raw_messages(recorded['path'])
    ]
    assert len(written) == sum(expected_counts(recorded).values())
    assert [(t, bytes(d), ts) for t, d, ts in recorded['tapped']] == written


def test_a_failing_tap_is_dropped_and_recording_goes_on(ros, tmp_path):
    calls = []

    def broken_tap(topic, data, timestamp):
        calls.append(topic)
        raise ConnectionError('viewer gone')

    spec = Topic('/tap_test/log', 'std_msgs/msg/String', latched=False, depth=10)
    publisher = ros.node('tap_test_pub').create_publisher(String, spec.name, reliable())
    recorder = BagRecorder(ros.node('tap_test_rec'), tmp_path / 'bag', [spec], tap=broken_tap)
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0)
    for n in range(3):
        publisher.publish(String(data=f'line {n}'))
        assert ros.spin_until(lambda n=n: recorder.counts[spec.name] == n + 1)
    recorder.close()
    assert calls == [spec.name]
    assert [raw.topic for raw in bag_types.iter_raw_messages(tmp_path / 'bag')] == [spec.name] * 3


def test_rosbags_reads_back_every_message_with_the_bags_own_types(recorded):
    store = bag_types.typestore_from_bag(recorded['path'])  # no rlgl_msgs from the ament index
    assert 'rlgl_msgs/msg/WorldState' in store.fielddefs
    received = {}
    with Reader(recorded['path']) as reader:
        assert {c.topic: c.msgcount for c in reader.connections} == expected_counts(recorded)
        for connection, timestamp, data in reader.messages():
            received.setdefault(connection.topic, []).append(
                (store.deserialize_cdr(data, connection.msgtype), timestamp)
            )
    for topic, messages in recorded['sent'].items():
        assert len(received[topic]) == len(messages), topic
        for (got, got_ns), (want, want_ns) in zip(received[topic], messages):
            assert_same(got, want)
            assert got_ns == want_ns, f'{topic}: timestamp {got_ns} != {want_ns}'


def test_metadata_is_v9_mcap_and_latched_topics_stay_latched(recorded):
    import yaml

    info = yaml.safe_load((recorded['path'] / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information'
    ]
    assert info['version'] == 9
    assert info['storage_identifier'] == 'mcap'
    assert info['relative_file_paths'] == ['game.mcap']
    topics = {t['topic_metadata']['name']: t for t in info['topics_with_message_count']}
    assert {name: t['message_count'] for name, t in topics.items()} == expected_counts(recorded)
    for name in ('/doll/light', '/doll/schedule'):
        (qos,) = topics[name]['topic_metadata']['offered_qos_profiles']
        assert (qos['durability'], qos['reliability'], qos['depth']) == (
            'transient_local',
            'reliable',
            1,
        )
    (qos,) = topics['/world/state']['topic_metadata']['offered_qos_profiles']
    assert qos['durability'] == 'volatile'
    hashes = bag_types.rosidl_type_hashes()
    assert (
        topics['/doll/light']['topic_metadata']['type_description_hash']
        == hashes['rlgl_msgs/msg/Light']
    )
    with Reader(recorded['path']) as reader:  # and rosbags parses it back as Qos
        light = next(c for c in reader.connections if c.topic == '/doll/light')
        assert light.ext.offered_qos_profiles[0].durability.name == 'TRANSIENT_LOCAL'


def test_mcap_reads_back_every_message(recorded):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    received = {}
    with open(recorded['path'] / 'game.mcap', 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None and summary.statistics.message_count == sum(
            expected_counts(recorded).values()
        )
        latched_qos = {
            c.topic: c.metadata['offered_qos_profiles'] for c in summary.channels.values()
        }
        assert 'durability: transient_local' in latched_qos['/doll/light']
        for schema, channel, message, decoded in reader.iter_decoded_messages(
            log_time_order=False
        ):
            assert schema.encoding == 'ros2msg' and channel.message_encoding == 'cdr'
            received.setdefault(channel.topic, []).append((decoded, message.log_time))
    for topic, messages in recorded['sent'].items():
        assert [t for _, t in received[topic]] == [t for _, t in messages], topic
        for (got, _), (want, _) in zip(received[topic], messages):
            assert_same(got, want)


def test_hashes_of_rosbags_equal_the_ones_rosidl_generated():
    store = bag_types.jazzy_typestore()
    hashes = bag_types.rosidl_type_hashes()
    assert set(hashes) >= {
        f'rlgl_msgs/msg/{n}'
        for n in ('Light', 'Schedule', 'WorldState', 'Command', 'Verdict', 'GameStats')
    }
    for type_name, rosidl_hash in hashes.items():
        assert rosidl_hash.startswith('RIHS01_')
        assert store.hash_rihs01(type_name) == rosidl_hash, type_name


def test_hash_on_the_wire_equals_rosbags_hash(ros):
    """What rclpy announces in discovery (TopicEndpointInfo.topic_type_hash) is the same hash."""
    node = ros.node('hash_probe')
    node.create_publisher(rlgl_msg.WorldState, '/hash_probe/state', reliable())
    assert ros.spin_until(lambda: node.get_publishers_info_by_topic('/hash_probe/state'))
    (info,) = node.get_publishers_info_by_topic('/hash_probe/state')
    assert str(info.topic_type_hash) == bag_types.jazzy_typestore().hash_rihs01(
        'rlgl_msgs/msg/WorldState'
    )


def test_typestore_from_an_explicit_directory_and_a_clear_error_without_one(tmp_path):
    source = Path(__file__).resolve().parents[1] / 'src' / 'rlgl_msgs' / 'msg'
    store = bag_types.jazzy_typestore(source)
    assert (
        store.hash_rihs01('rlgl_msgs/msg/Light')
        == bag_types.rosidl_type_hashes()['rlgl_msgs/msg/Light']
    )
    with pytest.raises(FileNotFoundError, match='share/rlgl_msgs/msg'):
        bag_types.find_msg_dir(prefix_path=str(tmp_path))


def test_stamp_read_from_raw_cdr_in_both_byte_orders():
    store = get_typestore(Stores.ROS2_JAZZY)
    assert starts_with_time(store, 'std_msgs/msg/Header')
    assert starts_with_time(store, 'rosgraph_msgs/msg/Clock')
    assert starts_with_time(bag_types.jazzy_typestore(), 'rlgl_msgs/msg/Verdict')
    assert not starts_with_time(store, 'std_msgs/msg/String')
    assert not starts_with_time(store, 'visualization_msgs/msg/MarkerArray')
    clock = store.types['rosgraph_msgs/msg/Clock'](
        store.types['builtin_interfaces/msg/Time'](7, 250)
    )
    little = bytes(store.serialize_cdr(clock, 'rosgraph_msgs/msg/Clock', little_endian=True))
    big = bytes(store.serialize_cdr(clock, 'rosgraph_msgs/msg/Clock', little_endian=False))
    assert little[:2] != big[:2]
    assert stamp_ns(little) == stamp_ns(big) == 7_000_000_250


def test_refuses_a_non_empty_out_dir_and_bad_topics(ros, tmp_path):
    node = ros.node('recorder_refuses')
    taken = tmp_path / 'taken'
    taken.mkdir()
    (taken / 'metadata.yaml').write_text('an earlier recording')
    with pytest.raises(FileExistsError, match=str(taken)):
        BagRecorder(node, taken, TOPICS[:1])
    assert (taken / 'metadata.yaml').read_text() == 'an earlier recording'
    with pytest.raises(ValueError, match='rlgl_msgs/msg/Nope'):
        BagRecorder(
            node, tmp_path / 'a', [Topic('/x', 'rlgl_msgs/msg/Nope', latched=False, depth=10)]
        )
    with pytest.raises(ValueError, match="'doll/light'"):
        BagRecorder(
            node,
            tmp_path / 'b',
            [Topic('doll/light', 'rlgl_msgs/msg/Light', latched=True, depth=1)],
        )
    assert not (tmp_path / 'a').exists() and not (tmp_path / 'b').exists()
    empty = tmp_path / 'empty'
    empty.mkdir()
    with BagRecorder(node, empty, TOPICS[:1]) as recorder:  # an existing empty directory is fine
        assert recorder.counts == {'/doll/light': 0}
    assert recorder.closed and (empty / 'metadata.yaml').exists()


def test_a_fed_topic_is_recorded_as_handed_over_without_a_subscription(ros, tmp_path):
    """What a node of the recorder's process sends or hears (the world: state, clock, commands)
    is handed over by record(): the bag holds it, stamped as a subscription's would be, and no
    DDS subscription is made for it. Bad names are refused by name."""
    node = ros.node('recorder_fed')
    with pytest.raises(ValueError, match="'/nope'"):
        BagRecorder(node, tmp_path / 'bad', TOPICS, fed=['/clock', '/nope'])
    assert not (tmp_path / 'bad').exists()
    path = tmp_path / 'fed'
    recorder = BagRecorder(node, path, TOPICS, fed=['/clock', '/player_01/cmd'])
    subscribed = {
        name for name, _ in node.get_subscriber_names_and_types_by_node('recorder_fed', '/')
    }
    assert '/clock' not in subscribed and '/player_01/cmd' not in subscribed
    assert '/world/state' in subscribed
    clock = stamped(Clock(), 7, 250_000_000)
    recorder.record('/clock', serialize_message(clock))
    recorder.record('/player_01/cmd', serialize_message(command(3)))
    with pytest.raises(ValueError, match="'/world/state'"):
        recorder.record('/world/state', serialize_message(world_state(1)))
    assert recorder.counts['/clock'] == recorder.counts['/player_01/cmd'] == 1
    recorder.close()
    store = bag_types.jazzy_typestore()
    with Reader(path) as reader:
        got = [
            (c.topic, t, store.deserialize_cdr(raw, c.msgtype)) for c, t, raw in reader.messages()
        ]
    assert [(topic, t) for topic, t, _ in got] == [
        ('/clock', 7_250_000_000),
        ('/player_01/cmd', 7_250_000_000),  # unstamped: the latest stamp seen
    ]
    assert got[1][2].step == 3 and got[1][2].pair_h.tolist() == [0.25, 4.0]


KILLED_WRITER = textwrap.dedent("""
    import sys, time
    from pathlib import Path
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rlgl_doll.qos import qos
    from rlgl_doll.topics import Topic
    from rlgl_msgs.msg import WorldState
    from rlgl_world.ros.recorder import BagRecorder

    context = Context()
    rclpy.init(context=context)
    executor = SingleThreadedExecutor(context=context)
    node = rclpy.create_node('killed_recorder', context=context)
    executor.add_node(node)
    topic = '/killed/state'
    spec = Topic(topic, 'rlgl_msgs/msg/WorldState', latched=False, depth=100)
    recorder = BagRecorder(node, Path(sys.argv[1]), [spec], flush_period=0.2)
    publisher = node.create_publisher(WorldState, topic, qos(spec))

    def spin_until(predicate):
        while not predicate():
            executor.spin_once(timeout_sec=0.05)

    spin_until(lambda: publisher.get_subscription_count() > 0)
    for step in range(1, 21):
        message = WorldState(step=step)
        message.header.stamp.sec = step
        publisher.publish(message)
    spin_until(lambda: recorder.counts[topic] == 20)
    end = time.monotonic() + 0.6  # three flush periods
    spin_until(lambda: time.monotonic() > end)
    for step in range(21, 26):  # recorded but never flushed: lost when killed
        message = WorldState(step=step)
        message.header.stamp.sec = step
        publisher.publish(message)
    spin_until(lambda: recorder.counts[topic] == 25)
    print('RECORDED', recorder.writer_pid, flush=True)
    time.sleep(60)
""")


def start_killed_writer(bag):
    """The KILLED_WRITER script, in a session of its own, once it has recorded: (process, the
    pid of its bag writer process)."""
    process = subprocess.Popen(
        [sys.executable, '-c', KILLED_WRITER, str(bag)],
        stdout=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    words = process.stdout.readline().split()
    if words[:1] != ['RECORDED']:
        process.kill()
        process.wait(timeout=10)
        pytest.fail('the recording process did not get to record')
    return process, int(words[1])


def test_a_killed_recorder_leaves_every_flushed_message_readable(tmp_path):
    """The game's process and the bag's writer killed together (SIGKILL to the process group)."""
    bag = tmp_path / 'killed'
    process, _ = start_killed_writer(bag)
    try:
        os.killpg(process.pid, signal.SIGKILL)
    finally:
        process.kill()
        process.wait(timeout=10)
    assert process.returncode == -signal.SIGKILL
    assert not (bag / 'metadata.yaml').exists()

    # rosbags' readers want metadata.yaml (directory) and the MCAP footer (file): both refuse.
    from rosbags.rosbag2 import ReaderError

    with pytest.raises(FileNotFoundError, match='metadata'):
        Reader(bag)
    with pytest.raises(ReaderError, match='magic'):
        Reader(bag / 'killed.mcap').open()

    # The sequential readers get everything flushed: the 20 messages before the flush periods.
    store = bag_types.typestore_from_bag(bag)
    raw = list(bag_types.iter_raw_messages(bag))
    steps = [store.deserialize_cdr(m.data, m.msgtype).step for m in raw]
    assert steps == list(range(1, 21))
    assert [m.timestamp for m in raw] == [s * 1_000_000_000 for s in steps]

    from mcap.exceptions import EndOfFile
    from mcap.reader import NonSeekingReader
    from mcap_ros2.decoder import DecoderFactory

    decoded = []
    with open(bag / 'killed.mcap', 'rb') as stream:
        try:
            for _, _, _, message in NonSeekingReader(
                stream, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages(log_time_order=False):
                decoded.append(message.step)
        except EndOfFile:
            pass
    assert decoded == list(range(1, 21))

    # recover_bag rewrites it as a complete bag that rosbags' AnyReader opens, QoS and stamps kept.
    from rosbags.highlevel import AnyReader

    assert bag_types.recover_bag(bag, tmp_path / 'recovered') == {'/killed/state': 20}
    with AnyReader([tmp_path / 'recovered']) as reader:
        (connection,) = reader.connections
        assert connection.ext.offered_qos_profiles[0].depth == 100
        assert connection.digest == bag_types.rosidl_type_hashes()['rlgl_msgs/msg/WorldState']
        assert [(t, reader.deserialize(d, c.msgtype).step) for c, t, d in reader.messages()] == [
            (s * 1_000_000_000, s) for s in range(1, 21)
        ]


def test_a_killed_game_process_leaves_a_finished_bag(tmp_path):
    """The game's process alone killed: its writer process finishes the bag (footer,
    metadata.yaml) with everything it was handed, every flushed message at least."""
    bag = tmp_path / 'killed'
    process, writer_pid = start_killed_writer(bag)
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout=10)
    deadline = time.monotonic() + 30
    while alive(writer_pid):
        assert time.monotonic() < deadline, 'the writer process did not end'
        time.sleep(0.05)
    with Reader(bag) as reader:
        store = bag_types.typestore_from_bag(bag)
        steps = [store.deserialize_cdr(d, c.msgtype).step for c, _, d in reader.messages()]
    # 21-25 were recorded after the last flush: handed over only if a flush or batch came since
    assert steps in [list(range(1, last + 1)) for last in range(20, 26)], steps


def test_flush_is_what_makes_a_killed_bag_readable(ros, tmp_path):
    """Without a flush rosbags keeps the chunk in memory: the file holds only the MCAP header."""
    node = ros.node('unflushed')
    topic = '/unflushed/state'
    recorder = BagRecorder(
        node,
        tmp_path / 'bag',
        [Topic(topic, 'rlgl_msgs/msg/WorldState', latched=False, depth=10)],
        flush_period=None,
    )
    publisher = node.create_publisher(rlgl_msg.WorldState, topic, reliable())
    assert ros.spin_until(lambda: publisher.get_subscription_count() > 0)
    publisher.publish(rlgl_msg.WorldState(step=1))
    assert ros.spin_until(lambda: recorder.counts[topic] == 1)
    mcap_file = tmp_path / 'bag' / 'bag.mcap'
    assert list(bag_types.iter_raw_messages(mcap_file)) == []
    recorder.flush()
    assert [m.topic for m in bag_types.iter_raw_messages(mcap_file)] == [topic]
    recorder.close()
    assert len(list(bag_types.iter_raw_messages(tmp_path / 'bag'))) == 1

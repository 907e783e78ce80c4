"""Synthetic bags for the snake_bag tests: exact CDR from rosbags' serializer (no rclpy)."""
from msg_schemas.definitions import message_definition, type_description_hash
from msg_schemas.qos import qos_profile_dict
import numpy as np
from rosbags.typesys import get_typestore, Stores
from snake_bag.bag_writer import BagWriter
from snake_bag.writer_options import WriterOptions

STORE = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_700_000_000_000_000_000


def stamp(ns):
    return STORE.types['builtin_interfaces/msg/Time'](sec=int(ns // 10**9),
                                                      nanosec=int(ns % 10**9))


def joint_state_cdr(ns, index, joints=3):
    types = STORE.types
    message = types['sensor_msgs/msg/JointState'](
        header=types['std_msgs/msg/Header'](stamp=stamp(ns), frame_id='world'),
        name=[f'joint_{j + 1}' for j in range(joints)],
        position=np.array([0.01 * index + j for j in range(joints)], dtype=np.float64),
        velocity=np.zeros(joints), effort=np.array([], dtype=np.float64))
    return bytes(STORE.serialize_cdr(message, 'sensor_msgs/msg/JointState'))


def pose_cdr(ns, x, y, yaw):
    types = STORE.types
    message = types['geometry_msgs/msg/PoseStamped'](
        header=types['std_msgs/msg/Header'](stamp=stamp(ns), frame_id='world'),
        pose=types['geometry_msgs/msg/Pose'](
            position=types['geometry_msgs/msg/Point'](x=x, y=y, z=0.0),
            orientation=types['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=np.sin(yaw / 2),
                                                              w=np.cos(yaw / 2))))
    return bytes(STORE.serialize_cdr(message, 'geometry_msgs/msg/PoseStamped'))


def add_topic(writer, name, type_name, durability='volatile'):
    writer.add_topic(name, type_name, message_definition(type_name),
                     [qos_profile_dict(history='unknown', depth=0, durability=durability)],
                     type_description_hash(type_name))


def write_sample_bag(folder, options=None, joint_topic='/js', pose_topic='/pose', count=200,
                     period_ns=5_000_000, seed=0):
    """
    Return a bag with JointState every ~period (jittered) and a PoseStamped every 4th step.

    Returns the list of (topic, log_time_ns, data) in log-time order.
    """
    rng = np.random.default_rng(seed)
    writer = BagWriter(folder, options or WriterOptions(compression='zstd'))
    add_topic(writer, joint_topic, 'sensor_msgs/msg/JointState')
    add_topic(writer, pose_topic, 'geometry_msgs/msg/PoseStamped')
    written = []
    t = T0
    for index in range(count):
        t += period_ns + int(rng.integers(-period_ns // 3, period_ns // 3))
        data = joint_state_cdr(t, index)
        writer.write(joint_topic, data, t, t - 1000, index)
        written.append((joint_topic, t, data))
        if index % 4 == 0:
            data = pose_cdr(t + 1, 0.5 + 0.001 * index, 1.0 - 0.002 * index, 1.5 + 0.01 * index)
            writer.write(pose_topic, data, t + 1, t, index // 4)
            written.append((pose_topic, t + 1, data))
    writer.close()
    return written


def write_system_bag(folder, seconds=4.0, with_command=True):
    """
    Write a bag of this system's contract topics from a closed-loop simulation of paper case 2.

    The 7-link robot: head_pose and joint_states at 20 Hz, joint_velocity_command if asked.

    Returns the SimulationResult.
    """
    from msg_schemas.contract import TOPICS
    from snake_control.scenario import load_scenario
    from snake_control.simulation import simulate

    scenario = load_scenario('case2')
    result = simulate(scenario.robot, scenario.initial_q, scenario.trajectory, scenario.gains,
                      seconds, 0.01, 0.05)
    types = STORE.types
    robot = result.robot
    writer = BagWriter(folder, WriterOptions(compression='zstd'))
    add_topic(writer, TOPICS['head_pose'].name, 'geometry_msgs/msg/PoseStamped')
    add_topic(writer, TOPICS['joint_states'].name, 'sensor_msgs/msg/JointState')
    if with_command:
        add_topic(writer, TOPICS['joint_velocity_command'].name, 'sensor_msgs/msg/JointState')
    for t, q, u in zip(result.times, result.q, result.u):
        ns = T0 + int(round(t * 1e9))
        writer.write(TOPICS['head_pose'].name, pose_cdr(ns, q[0], q[1], q[2]), ns, ns)
        joints = types['sensor_msgs/msg/JointState'](
            header=types['std_msgs/msg/Header'](stamp=stamp(ns), frame_id=''),
            name=list(robot.joint_names), position=np.asarray(q[3:], dtype=float),
            velocity=np.array([], dtype=float), effort=np.array([], dtype=float))
        writer.write(TOPICS['joint_states'].name,
                     bytes(STORE.serialize_cdr(joints, 'sensor_msgs/msg/JointState')), ns + 1,
                     ns + 1)
        if with_command:
            command = types['sensor_msgs/msg/JointState'](
                header=types['std_msgs/msg/Header'](stamp=stamp(ns), frame_id=''),
                name=list(robot.active_joint_names), position=np.array([], dtype=float),
                velocity=np.asarray(u, dtype=float), effort=np.array([], dtype=float))
            writer.write(TOPICS['joint_velocity_command'].name,
                         bytes(STORE.serialize_cdr(command, 'sensor_msgs/msg/JointState')),
                         ns + 2, ns + 2)
    writer.close()
    return result


def messages_of_complete_chunks(path):
    """
    Return ``(topic, data)`` of the messages in the complete chunks of a cut-off MCAP file.

    The file is what SIGKILL leaves (no summary, maybe a record cut in two), read with the mcap
    library's own stream reader.  Reading stops at the cut, which the library reports as
    :class:`mcap.exceptions.EndOfFile`; any other error (a corrupt chunk, a bad CRC) is raised.
    """
    from mcap.exceptions import EndOfFile
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import breakup_chunk, StreamReader
    channels, messages = {}, []
    with open(path, 'rb') as handle:
        try:
            for record in StreamReader(handle, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    inner = breakup_chunk(record)
                    channels.update({r.id: r.topic for r in inner if isinstance(r, Channel)})
                    messages += [(channels[r.channel_id], r.data) for r in inner
                                 if isinstance(r, Message)]
        except EndOfFile:   # the cut
            pass
    return messages

"""JointState CDR read without rclpy's conversion: the same fields as rclpy's own decoding."""
from hypothesis import given, strategies as st
from msg_schemas.errors import JointStateCdrError, MsgSchemaError
from msg_schemas.joint_state_cdr import JointStateReader
from msg_schemas.planar import stamp_seconds
import pytest
from rclpy.serialization import serialize_message
from sensor_msgs.msg import JointState

names = st.lists(st.text(min_size=0, max_size=12), max_size=8)
values = st.lists(st.floats(allow_nan=False, width=64), max_size=8)


def joint_state(frame_id, joint_names, positions, velocities, efforts, sec=3, nanosec=250):
    message = JointState(name=joint_names, position=positions, velocity=velocities,
                         effort=efforts)
    message.header.frame_id = frame_id
    message.header.stamp.sec, message.header.stamp.nanosec = sec, nanosec
    return message


@given(st.text(max_size=9), names, values, values, values,
       st.integers(0, 2 ** 31 - 1), st.integers(0, 999_999_999))
def test_every_field_reads_back_as_rclpy_wrote_it(frame_id, joint_names, positions, velocities,
                                                  efforts, sec, nanosec):
    message = joint_state(frame_id, joint_names, positions, velocities, efforts, sec, nanosec)
    state = JointStateReader().decode(serialize_message(message))
    assert state.names == tuple(joint_names)
    assert state.positions == tuple(positions)
    assert state.velocities == tuple(velocities)
    assert state.efforts == tuple(efforts)
    assert state.stamp == stamp_seconds(message.header.stamp)


def test_names_change_between_messages_of_one_reader():
    reader = JointStateReader()
    first = reader.decode(serialize_message(joint_state('', ['a', 'b'], [1.0, 2.0], [], [])))
    second = reader.decode(serialize_message(joint_state('', ['a', 'c'], [1.0, 2.0], [], [])))
    assert first.names == ('a', 'b') and second.names == ('a', 'c')


@pytest.mark.parametrize('cut', [3, 8, 13, 30, -14])
def test_truncated_bytes_are_refused_naming_the_type(cut):
    data = serialize_message(joint_state('world', ['joint_1', 'joint_2'], [0.5, 0.25],
                                         [0.1, 0.2], [0.3]))
    # (rclpy may append stray bytes after the last field: -14 cuts into the effort itself)
    with pytest.raises(JointStateCdrError, match='JointState') as error:
        JointStateReader().decode(data[:cut])
    assert isinstance(error.value, (MsgSchemaError, ValueError))


def test_big_endian_cdr_is_refused_with_what_it_is():
    data = serialize_message(joint_state('', ['a'], [0.5], [], []))
    with pytest.raises(JointStateCdrError, match='encapsulation 00000000'):
        JointStateReader().decode(b'\x00\x00\x00\x00' + data[4:])


def test_the_encapsulation_s_option_bytes_do_not_matter():
    """Bytes 2-3 are options: a middleware may put its padding count there."""
    data = serialize_message(joint_state('', ['a'], [0.5], [], []))
    assert JointStateReader().decode(data[:2] + b'\x00\x03' + data[4:]).positions == (0.5,)

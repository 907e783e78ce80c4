"""rosbag2 schema texts: ament lookup, depth-first dependencies each once, IDL fallback, hashes."""
import os
import re

from msg_schemas.definitions import (
    DefinitionCache,
    DELIMITER_LINE,
    message_definition,
    type_description_hash,
)
from msg_schemas.errors import DefinitionError
import pytest
from rosbags.typesys import get_typestore, Stores
from rosbags.typesys.msg import get_types_from_msg


def _types_from_schema(text, root):
    """Parse a ros2msg schema the way rosbags' reader splits it (80 '=' + 'MSG: ')."""
    parts = re.split(r'^={80}\nMSG: ', text, flags=re.M)
    types = dict(get_types_from_msg(parts[0], root))
    for part in parts[1:]:
        name, body = part.split('\n', 1)
        types.update(get_types_from_msg(body, name))
    return types


@pytest.mark.parametrize('type_name', [
    'sensor_msgs/msg/JointState', 'sensor_msgs/msg/Image', 'sensor_msgs/msg/CameraInfo',
    'geometry_msgs/msg/PoseStamped', 'geometry_msgs/msg/PoseArray',
    'diagnostic_msgs/msg/DiagnosticArray', 'rosgraph_msgs/msg/Clock',
    'visualization_msgs/msg/MarkerArray', 'rcl_interfaces/msg/Log'])
def test_schema_hashes_to_the_installed_type_hash(type_name):
    # The RIHS01 hash is computed from the parsed fields: a missing, duplicated or misordered
    # dependency, or a wrong separator, changes it or makes the parse fail.
    definition = message_definition(type_name)
    assert definition.encoding == 'ros2msg'
    store = get_typestore(Stores.EMPTY)
    store.register(_types_from_schema(definition.text, type_name))
    assert store.hash_rihs01(type_name) == type_description_hash(type_name)


def test_pose_stamped_dependencies_are_depth_first_sorted_and_once():
    text = message_definition('geometry_msgs/msg/PoseStamped').text
    headers = re.findall(r'^={80}\nMSG: (\S+)$', text, flags=re.M)
    # PoseStamped needs Header and Pose; Pose needs Point and Quaternion; Header needs Time.
    assert headers == ['geometry_msgs/Pose', 'geometry_msgs/Point', 'geometry_msgs/Quaternion',
                       'std_msgs/Header', 'builtin_interfaces/Time']
    share = os.path.join(os.environ['AMENT_PREFIX_PATH'].split(os.pathsep)[0], 'share')
    with open(os.path.join(share, 'geometry_msgs', 'msg', 'PoseStamped.msg')) as handle:
        root_text = handle.read()
    assert text.startswith(root_text + '\n' + DELIMITER_LINE + '\nMSG: geometry_msgs/Pose\n')


def test_a_type_without_msg_falls_back_to_idl(tmp_path):
    prefix = tmp_path / 'prefix'
    (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages').mkdir(parents=True)
    for package in ('idl_only_msgs', 'dep_msgs'):
        (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package).write_text('')
        (prefix / 'share' / package / 'msg').mkdir(parents=True)
    root_idl = ('#include "dep_msgs/msg/Inner.idl"\n\nmodule idl_only_msgs { module msg {\n'
                '  struct Outer { dep_msgs::msg::Inner inner; }; }; };\n')
    inner_idl = 'module dep_msgs { module msg {\n  struct Inner { double x; }; }; };\n'
    (prefix / 'share' / 'idl_only_msgs' / 'msg' / 'Outer.idl').write_text(root_idl)
    (prefix / 'share' / 'dep_msgs' / 'msg' / 'Inner.idl').write_text(inner_idl)
    definition = DefinitionCache([str(prefix)]).definition('idl_only_msgs/msg/Outer')
    assert definition.encoding == 'ros2idl'
    assert definition.text == (DELIMITER_LINE + '\nIDL: idl_only_msgs/msg/Outer\n' + root_idl
                               + '\n' + DELIMITER_LINE + '\nIDL: dep_msgs/msg/Inner\n'
                               + inner_idl)


def test_unknown_package_and_malformed_name_are_clear_errors(tmp_path):
    with pytest.raises(DefinitionError, match='no_such_msgs'):
        message_definition('no_such_msgs/msg/Thing')
    with pytest.raises(DefinitionError, match='not of the form'):
        message_definition('not a type')

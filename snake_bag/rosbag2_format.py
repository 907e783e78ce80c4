"""
rosbag2's on-disk conventions (Jazzy, metadata version 9), without rclpy.

What is reproduced here, from ``rosbag2_storage`` (``yaml.hpp``, ``qos.cpp``,
``metadata_io.cpp``) and ``rosbag2_storage_mcap`` (``mcap_storage.cpp``):

- ``metadata.yaml``: a map ``rosbag2_bagfile_information`` with, in this order, ``version`` (9),
  ``storage_identifier`` (``mcap``), ``duration.nanoseconds``,
  ``starting_time.nanoseconds_since_epoch``, ``message_count``, ``topics_with_message_count``
  (``topic_metadata`` {name, type, serialization_format, offered_qos_profiles,
  type_description_hash} and ``message_count``), ``compression_format``, ``compression_mode``
  (both ``""`` for MCAP chunk compression, which is a storage option), ``relative_file_paths``,
  ``files`` (path, starting_time, duration, message_count), ``custom_data`` and ``ros_distro``.
  Emitted in yaml-cpp's block style (2-space indent, sequences indented under their key,
  ``""`` for empty strings, ``~`` for null, no trailing newline).
- QoS profiles in the rosbag2 form of :mod:`msg_schemas.qos` (version 9 policy names; the
  integers of version <= 8 are read too).  The MCAP channel metadata ``offered_qos_profiles`` is
  the same list dumped as a YAML document (``[]`` when empty).
- The MCAP metadata record ``rosbag2`` with key ``serialized_metadata`` = the BagMetadata map
  (without the ``rosbag2_bagfile_information`` root) dumped the same way.
"""
import os
import re

from msg_schemas.errors import QosError
from msg_schemas.qos import qos_profile_dict, qos_profile_dict_from_yaml
from snake_bag.errors import MetadataError

METADATA_VERSION = 9
STORAGE_IDENTIFIER = 'mcap'
METADATA_FILENAME = 'metadata.yaml'
MCAP_PROFILE = 'ros2'
MESSAGE_ENCODING = 'cdr'
METADATA_RECORD_NAME = 'rosbag2'
METADATA_RECORD_KEY = 'serialized_metadata'
CHANNEL_QOS_KEY = 'offered_qos_profiles'
CHANNEL_TYPE_HASH_KEY = 'topic_type_hash'
ROS_DISTRO = os.environ.get('ROS_DISTRO', 'jazzy') or 'jazzy'


# ---------------------------------------------------------------------------------------------
# yaml-cpp style emitter

_PLAIN_SCALAR = re.compile(r'^[A-Za-z0-9_/][A-Za-z0-9_/.\-]*$')
_RESERVED = {'~', 'null', 'true', 'false', 'yes', 'no', 'on', 'off', 'y', 'n'}
_NUMBER = re.compile(r'^[-+]?(\.?[0-9]|0x|0o)')


def _scalar(value):
    if value is None:
        return '~'
    if value is True:
        return 'true'
    if value is False:
        return 'false'
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    text = str(value)
    if _PLAIN_SCALAR.match(text) and text.lower() not in _RESERVED and not _NUMBER.match(text):
        return text
    escaped = (text.replace('\\', '\\\\').replace('"', '\\"').replace('\n', '\\n')
               .replace('\t', '\\t'))
    return f'"{escaped}"'


def _is_block(value):
    return isinstance(value, (dict, list)) and len(value) > 0


def _inline_empty(value):
    return '{}' if isinstance(value, dict) else '[]'


def _emit(value, indent, lines):
    pad = ' ' * indent
    if isinstance(value, dict):
        for key, item in value.items():
            if _is_block(item):
                lines.append(f'{pad}{key}:')
                _emit(item, indent + 2, lines)
            elif isinstance(item, (dict, list)):
                lines.append(f'{pad}{key}: {_inline_empty(item)}')
            else:
                lines.append(f'{pad}{key}: {_scalar(item)}')
    elif isinstance(value, list):
        for item in value:
            if isinstance(item, dict) and item:
                sub = []
                _emit(item, indent + 2, sub)
                sub[0] = f'{pad}- ' + sub[0][indent + 2:]
                lines.extend(sub)
            elif isinstance(item, list) and item:
                sub = []
                _emit(item, indent + 2, sub)
                sub[0] = f'{pad}- ' + sub[0][indent + 2:]
                lines.extend(sub)
            elif isinstance(item, (dict, list)):
                lines.append(f'{pad}- {_inline_empty(item)}')
            else:
                lines.append(f'{pad}- {_scalar(item)}')
    else:
        lines.append(pad + _scalar(value))


def dump_yaml(value):
    """``value`` (dicts in insertion order, lists, scalars) as yaml-cpp's ``YAML::Dump`` does."""
    if isinstance(value, (dict, list)) and not value:
        return _inline_empty(value)
    lines = []
    _emit(value, 0, lines)
    return '\n'.join(lines)


# ---------------------------------------------------------------------------------------------
# QoS

def parse_qos_profiles(value):
    """
    Offered QoS profiles (list of dicts or a YAML string of one) -> normalized dicts.

    Accepts version 9 (names) and version <= 8 (integers, as a YAML string) entries.
    """
    import yaml
    if value is None or value == '' or value == []:
        return []
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError as error:
            raise MetadataError(f'offered_qos_profiles is not valid YAML: {error}') from None
        if value is None:
            return []
    if not isinstance(value, list):
        raise MetadataError(f'offered_qos_profiles must be a list, got {type(value).__name__}')
    profiles = []
    for index, entry in enumerate(value):
        if not isinstance(entry, dict):
            raise MetadataError(f'offered_qos_profiles[{index}] must be a map, got {entry!r}')
        try:
            profiles.append(qos_profile_dict_from_yaml(entry))
        except QosError as error:
            raise MetadataError(f'offered_qos_profiles[{index}]: {error}') from None
    return profiles


def channel_qos_metadata(profiles):
    """
    Return the MCAP channel metadata value ``offered_qos_profiles``.

    ``YAML::Dump`` of the list.
    """
    return dump_yaml(list(profiles))


def adapt_request_to_offers(profiles):
    """
    (reliability, durability) a recorder requests to match every publisher (qos.cpp).

    Reliable only if every publisher is reliable; transient-local only if every publisher is.
    """
    if not profiles:
        return 'reliable', 'volatile'
    reliable = all(p['reliability'] == 'reliable' for p in profiles)
    transient = all(p['durability'] == 'transient_local' for p in profiles)
    return ('reliable' if reliable else 'best_effort',
            'transient_local' if transient else 'volatile')


def adapt_offer_to_recorded_offers(profiles):
    """
    Return the profile a player offers (qos.cpp).

    The recorded one if all publishers agreed on the policies that affect compatibility, else the
    default (reliable, volatile).
    """
    if not profiles:
        return qos_profile_dict()
    keys = ('reliability', 'durability', 'deadline', 'liveliness', 'liveliness_lease_duration')
    first = profiles[0]
    if all(all(p[k] == first[k] for k in keys) for p in profiles[1:]):
        chosen = dict(first)
        chosen['history'] = 'keep_last'
        chosen['depth'] = 10
        return chosen
    return qos_profile_dict()


# ---------------------------------------------------------------------------------------------
# BagMetadata

def file_information(path, starting_time_ns, duration_ns, message_count):
    return {
        'path': path,
        'starting_time': {'nanoseconds_since_epoch': int(starting_time_ns)},
        'duration': {'nanoseconds': int(duration_ns)},
        'message_count': int(message_count),
    }


def topic_information(name, type_name, offered_qos_profiles, type_description_hash,
                      message_count, serialization_format=MESSAGE_ENCODING):
    return {
        'topic_metadata': {
            'name': name,
            'type': type_name,
            'serialization_format': serialization_format,
            'offered_qos_profiles': list(offered_qos_profiles),
            'type_description_hash': type_description_hash,
        },
        'message_count': int(message_count),
    }


def bag_metadata(starting_time_ns, duration_ns, message_count, topics, files,
                 custom_data=None, ros_distro=ROS_DISTRO):
    """Return the BagMetadata map (what goes under ``rosbag2_bagfile_information``)."""
    return {
        'version': METADATA_VERSION,
        'storage_identifier': STORAGE_IDENTIFIER,
        'duration': {'nanoseconds': int(duration_ns)},
        'starting_time': {'nanoseconds_since_epoch': int(starting_time_ns)},
        'message_count': int(message_count),
        'topics_with_message_count': list(topics),
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f['path'] for f in files],
        'files': list(files),
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': ros_distro,
    }


def metadata_yaml_text(metadata):
    """Return the text of metadata.yaml for a BagMetadata map."""
    return dump_yaml({'rosbag2_bagfile_information': metadata})


def write_metadata_yaml(folder, metadata):
    """Write ``folder/metadata.yaml`` atomically (temp file, fsync, rename)."""
    path = os.path.join(folder, METADATA_FILENAME)
    temporary = path + '.tmp'
    with open(temporary, 'w', encoding='utf-8') as handle:
        handle.write(metadata_yaml_text(metadata))
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(temporary, path)
    return path


def read_metadata_yaml(folder):
    """
    Return the BagMetadata map of ``folder/metadata.yaml``.

    :class:`MetadataError` if malformed.
    """
    import yaml
    path = os.path.join(folder, METADATA_FILENAME)
    try:
        with open(path, encoding='utf-8') as handle:
            document = yaml.safe_load(handle)
    except yaml.YAMLError as error:
        raise MetadataError(f'{path} is not valid YAML: {error}') from None
    except UnicodeDecodeError:
        raise MetadataError(f'{path} is not a text file') from None
    if not isinstance(document, dict) or not isinstance(
            document.get('rosbag2_bagfile_information'), dict):
        raise MetadataError(f'{path} has no map rosbag2_bagfile_information')
    info = document['rosbag2_bagfile_information']
    for field in ('version', 'storage_identifier', 'relative_file_paths'):
        if field not in info:
            raise MetadataError(f'{path}: rosbag2_bagfile_information has no field {field!r}')
    if not isinstance(info['relative_file_paths'], list):
        raise MetadataError(f'{path}: relative_file_paths must be a list, got '
                            f'{info["relative_file_paths"]!r}')
    return info

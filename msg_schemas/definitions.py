r"""
Message definitions (schema texts) exactly as rosbag2 writes them into MCAP, and type hashes.

rosbag2's MCAP storage plugin (``rosbag2_storage_mcap/src/message_definition_cache.cpp``) builds
the schema of a channel like this, and so does :func:`message_definition`:

- The package of ``pkg/msg/Type`` is found through the ament index (the marker
  ``<prefix>/share/ament_index/resource_index/packages/<pkg>`` of the first prefix of
  ``AMENT_PREFIX_PATH`` that has it); the definition is ``<prefix>/share/<pkg>/msg/Type.msg``,
  verbatim (comments included).
- Its dependencies are the non-primitive field types named at the start of a line (``pkg/Type``,
  or ``Type`` = same package), in sorted order; each is appended depth-first, once per schema, as
  ``"\n" + "=" * 80 + "\nMSG: pkg/Type\n" + text``.
- A type without a ``.msg`` (defined in ``.idl`` only) falls back to the ``.idl`` files: the text
  starts with the delimiter of the root, ``"=" * 80 + "\nIDL: pkg/msg/Type\n"``, dependencies are
  the ``#include "pkg/msg/Dep.idl"`` lines, and the schema encoding is ``ros2idl``.

The type hash (``RIHS01_<sha256>``, REP 2011) is read from the ``Type.json`` that
``rosidl_generator_type_description`` installs beside the ``.msg``; rosbag2 stores it as the
channel's ``topic_type_hash`` and as ``type_description_hash`` in metadata.yaml.

Pure Python; no rclpy.
"""
from dataclasses import dataclass
import json
import os
import re
import sys

from msg_schemas.errors import DefinitionError, DefinitionNotFoundError

#: The separator line rosbag2 (and rosbags, which rejects anything else) uses between definitions.
DELIMITER_LINE = '=' * 80
ENCODING_MSG = 'ros2msg'
ENCODING_IDL = 'ros2idl'
#: rosbag2 gives up past this nesting depth (MESSAGE_DEFINITION_SOURCE_MAX_RECURSION_DEPTH).
MAX_RECURSION_DEPTH = 50

# The same three regular expressions as message_definition_cache.cpp.  C++ std::regex
# (ECMAScript, no multiline flag) and Python re agree on these: '^' only matches at the start.
_PACKAGE_TYPENAME = re.compile(r'^([a-zA-Z][a-zA-Z0-9_]*)/((?:msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$')
_MSG_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_IDL_FIELD_TYPE = re.compile(r'(?:^|\n)#include\s+(?:"|<)([a-zA-Z0-9_/]+)\.idl(?:"|>)')
_PRIMITIVE_TYPES = frozenset({
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16', 'int32',
    'uint32', 'int64', 'uint64', 'string'})


@dataclass(frozen=True)
class MessageDefinition:
    """
    A schema as stored in an MCAP Schema record: ``name`` (``pkg/msg/Type``), ``encoding``.

    ``ros2msg`` or ``ros2idl``) and ``text`` (the full definition, dependencies included.
    """

    name: str
    encoding: str
    text: str

    @property
    def data(self):
        """Return the schema bytes (UTF-8)."""
        return self.text.encode('utf-8')


def ament_prefixes(prefixes=None):
    """
    Return the ament prefixes to search.

    ``prefixes`` if given, else ``AMENT_PREFIX_PATH``, else the prefix of this Python environment
    when it holds an ament index (a venv with the ROS 2 wheels: the message definitions are
    installed there, so nothing needs to be exported).
    """
    if prefixes is not None:
        return [str(p) for p in prefixes]
    value = os.environ.get('AMENT_PREFIX_PATH', '')
    found = [p for p in value.split(os.pathsep) if p]
    if found:
        return found
    if os.path.isdir(os.path.join(sys.prefix, 'share', 'ament_index', 'resource_index')):
        return [sys.prefix]
    raise DefinitionError(f'no message definitions: AMENT_PREFIX_PATH is not set and {sys.prefix} '
                          'has no ament index; source the ROS 2 setup file (. /opt/ros/jazzy/'
                          'setup.sh or install/setup.sh) or set AMENT_PREFIX_PATH')


def package_share_directory(package, prefixes=None):
    """``<prefix>/share/<package>`` of the first ament prefix that registers ``package``."""
    for prefix in ament_prefixes(prefixes):
        marker = os.path.join(prefix, 'share', 'ament_index', 'resource_index', 'packages',
                              package)
        if os.path.isfile(marker):
            return os.path.join(prefix, 'share', package)
    raise DefinitionNotFoundError(
        f'package {package!r} is not in the ament index (prefixes: {ament_prefixes(prefixes)})')


def _split_type_name(type_name):
    match = _PACKAGE_TYPENAME.match(type_name)
    if not match:
        raise DefinitionError(f'type name {type_name!r} is not of the form pkg/msg/Type or '
                              'pkg/Type')
    package, namespace, short = match.group(1), match.group(2), match.group(3)
    return package, (namespace or 'msg/').rstrip('/'), short


def _parse_dependencies(encoding, text, package):
    if encoding == ENCODING_IDL:
        return sorted(set(_IDL_FIELD_TYPE.findall(text)))
    dependencies = set()
    for field_type in _MSG_FIELD_TYPE.findall(text):
        if field_type in _PRIMITIVE_TYPES:
            continue
        dependencies.add(field_type if '/' in field_type else f'{package}/{field_type}')
    # std::set<std::string> iterates in byte order, as sorted() does for ASCII names.
    return sorted(dependencies)


def _delimiter(encoding, name):
    tag = 'IDL' if encoding == ENCODING_IDL else 'MSG'
    return f'{DELIMITER_LINE}\n{tag}: {name}\n'


class DefinitionCache:
    """Loads and joins definitions like rosbag2's MessageDefinitionCache (one per recorder)."""

    def __init__(self, prefixes=None):
        self._prefixes = None if prefixes is None else list(prefixes)
        self._texts = {}
        self._full = {}

    def _load(self, encoding, name):
        key = (encoding, name)
        if key not in self._texts:
            package, namespace, short = _split_type_name(name)
            extension = '.idl' if encoding == ENCODING_IDL else '.msg'
            path = os.path.join(package_share_directory(package, self._prefixes), namespace,
                                short + extension)
            try:
                with open(path, encoding='utf-8') as handle:
                    text = handle.read()
            except FileNotFoundError:
                raise DefinitionNotFoundError(f'no {extension} definition for {name!r} '
                                              f'(looked for {path})') from None
            self._texts[key] = (text, _parse_dependencies(encoding, text, package))
        return self._texts[key]

    def _full_text(self, encoding, root):
        seen = set()

        def append_recursive(name, depth):
            if depth <= 0:
                raise DefinitionError(f'reached the maximum recursion depth resolving {root!r}')
            text, dependencies = self._load(encoding, name)
            parts = [text]
            for dependency in dependencies:
                if dependency not in seen:
                    seen.add(dependency)
                    parts.append('\n')
                    parts.append(_delimiter(encoding, dependency))
                    parts.append(append_recursive(dependency, depth - 1))
            return ''.join(parts)

        if encoding == ENCODING_IDL:
            return _delimiter(encoding, root) + append_recursive(root, MAX_RECURSION_DEPTH)
        return append_recursive(root, MAX_RECURSION_DEPTH)

    def definition(self, type_name):
        """Return the :class:`MessageDefinition` of ``type_name`` (``pkg/msg/Type``)."""
        if type_name not in self._full:
            _split_type_name(type_name)
            try:
                text, encoding = self._full_text(ENCODING_MSG, type_name), ENCODING_MSG
            except DefinitionNotFoundError:
                # rosbag2 falls back to IDL for the whole schema when any .msg is missing.
                text, encoding = self._full_text(ENCODING_IDL, type_name), ENCODING_IDL
            self._full[type_name] = MessageDefinition(type_name, encoding, text)
        return self._full[type_name]

    def type_hash(self, type_name):
        """Return the ``RIHS01_...`` hash of ``type_name`` from its installed ``Type.json``."""
        package, namespace, short = _split_type_name(type_name)
        path = os.path.join(package_share_directory(package, self._prefixes), namespace,
                            short + '.json')
        full_name = f'{package}/{namespace}/{short}'
        try:
            with open(path, encoding='utf-8') as handle:
                hashes = json.load(handle)['type_hashes']
        except FileNotFoundError:
            raise DefinitionNotFoundError(f'no type description {path} for {type_name!r}') \
                from None
        except (ValueError, KeyError, TypeError) as error:
            raise DefinitionError(f'type description {path} is malformed: {error}') from None
        for entry in hashes:
            if entry.get('type_name') == full_name:
                return entry['hash_string']
        raise DefinitionError(f'type description {path} has no hash for {full_name!r}')


_DEFAULT_CACHE = None


def _default_cache():
    global _DEFAULT_CACHE
    if _DEFAULT_CACHE is None:
        _DEFAULT_CACHE = DefinitionCache()
    return _DEFAULT_CACHE


def message_definition(type_name, prefixes=None):
    r"""
    rosbag2's schema for ``type_name``: a :class:`MessageDefinition` (name, encoding, text).

    >>> lines = message_definition('std_msgs/msg/Header').text.split('\n')
    >>> lines[lines.index('=' * 80) + 1]
    'MSG: builtin_interfaces/Time'
    """
    cache = _default_cache() if prefixes is None else DefinitionCache(prefixes)
    return cache.definition(type_name)


def type_description_hash(type_name, prefixes=None):
    """Return the RIHS01 type hash of ``type_name`` as installed (e.g. ``RIHS01_a13e...``)."""
    cache = _default_cache() if prefixes is None else DefinitionCache(prefixes)
    return cache.type_hash(type_name)

"""
ROS parameter descriptors and diagnostic levels, built one way for every node of the project.

``kind`` names a parameter's type: ``'string'``, ``'string_array'``, ``'double'``,
``'double_array'``, ``'integer'`` or ``'bool'``.  A range (``low``, ``high``, both inclusive) is an
``IntegerRange`` for ``'integer'`` and a ``FloatingPointRange`` otherwise; rclpy rejects a value
(also a ``-p`` override) outside it.

    >>> descriptor = parameter_descriptor('rate [Hz]', 'double', 0.1, 500.0, read_only=True)
    >>> descriptor.floating_point_range[0].to_value, descriptor.read_only
    (500.0, True)
    >>> parameter_descriptor('seed', 'integer', 0, 2 ** 31 - 1).integer_range[0].from_value
    0
    >>> diagnostic_level('WARN') == diagnostic_level('warn') == DiagnosticStatus.WARN
    True
"""
from diagnostic_msgs.msg import DiagnosticStatus
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType

PARAMETER_TYPES = {'string': ParameterType.PARAMETER_STRING,
                   'string_array': ParameterType.PARAMETER_STRING_ARRAY,
                   'double': ParameterType.PARAMETER_DOUBLE,
                   'double_array': ParameterType.PARAMETER_DOUBLE_ARRAY,
                   'integer': ParameterType.PARAMETER_INTEGER,
                   'bool': ParameterType.PARAMETER_BOOL}

#: diagnostic_msgs/DiagnosticStatus levels by name
DIAGNOSTIC_LEVELS = {'OK': DiagnosticStatus.OK, 'WARN': DiagnosticStatus.WARN,
                     'ERROR': DiagnosticStatus.ERROR, 'STALE': DiagnosticStatus.STALE}


def parameter_descriptor(description, kind=None, low=None, high=None, *, read_only=False):
    """
    Return the ``ParameterDescriptor`` of a parameter: its ``description``, type ``kind``.

    Module docstring; ``None``: the type of the declared default), the inclusive range ``[low,
    high]`` when both are given, and ``read_only`` (rclpy refuses changes after start.
    """
    if kind is not None and kind not in PARAMETER_TYPES:
        raise ValueError(f'kind: must be one of {", ".join(PARAMETER_TYPES)}, got {kind!r}')
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if kind is not None:
        descriptor.type = PARAMETER_TYPES[kind]
    if low is not None and high is not None:
        if kind == 'integer':
            descriptor.integer_range = [IntegerRange(from_value=int(low), to_value=int(high),
                                                     step=1)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(low), to_value=float(high), step=0.0)]
    return descriptor


def diagnostic_level(name):
    """
    Return the ``DiagnosticStatus`` level called ``name`` (OK, WARN, ERROR or STALE, in any case).

    As the message class defines it, a one-byte ``bytes``.
    """
    try:
        return DIAGNOSTIC_LEVELS[str(name).upper()]
    except KeyError:
        raise ValueError(f'diagnostic level: must be one of {", ".join(DIAGNOSTIC_LEVELS)}, '
                         f'got {name!r}') from None


def status_name_prefix(node):
    """
    Return the node part of its ``DiagnosticStatus`` names.

    The fully qualified node name without the leading ``/``, so that the statuses of two robots'
    nodes on the one global ``/diagnostics`` stay apart, while a node in the root namespace keeps
    its plain name.

    >>> from types import SimpleNamespace
    >>> status_name_prefix(SimpleNamespace(get_fully_qualified_name=lambda: '/driver_node'))
    'driver_node'
    >>> status_name_prefix(SimpleNamespace(get_fully_qualified_name=lambda: '/snake2/driver_node'))
    'snake2/driver_node'
    """
    return node.get_fully_qualified_name().lstrip('/')

"""snake_common.parameters: the descriptor every node declares with, and diagnostic levels."""
from diagnostic_msgs.msg import DiagnosticStatus
import pytest
from rcl_interfaces.msg import ParameterType
from snake_common.parameters import diagnostic_level, parameter_descriptor


def test_a_range_is_integer_for_integers_and_floating_point_otherwise():
    integer = parameter_descriptor('seed', 'integer', 0, 100)
    assert integer.type == ParameterType.PARAMETER_INTEGER and not integer.floating_point_range
    assert (integer.integer_range[0].from_value, integer.integer_range[0].to_value) == (0, 100)
    double = parameter_descriptor('rate [Hz]', 'double', 1, 500, read_only=True)
    assert double.read_only and not double.integer_range
    assert (double.floating_point_range[0].from_value,
            double.floating_point_range[0].to_value) == (1.0, 500.0)
    untyped = parameter_descriptor('port')
    assert untyped.type == ParameterType.PARAMETER_NOT_SET and not untyped.read_only
    assert not untyped.integer_range and not untyped.floating_point_range


def test_an_unknown_kind_or_level_is_named():
    with pytest.raises(ValueError, match="kind: must be one of .*, got 'float'"):
        parameter_descriptor('rate', 'float', 0.0, 1.0)
    with pytest.raises(ValueError, match='diagnostic level: must be one of OK, WARN, ERROR, '
                                         "STALE, got 'FINE'"):
        diagnostic_level('FINE')


def test_levels_are_the_message_s_constants():
    assert [diagnostic_level(name) for name in ('OK', 'warn', 'Error', 'STALE')] == [
        DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR, DiagnosticStatus.STALE]

"""
Numbers in YAML files: plain numbers or small arithmetic expressions with ``pi``.

The paper writes its initial states as ``pi/90`` and ``pi - 0.05``; YAML has no such numbers, so
the configuration files may write them as strings, evaluated here by a restricted parser (numbers,
``pi``, ``+ - * / **``, parentheses; nothing else, no names, no calls).

    >>> number('pi/2')
    1.5707963267948966
    >>> number('3*pi/4 - 0.05', field='w0[2]')
    2.306194490192345
    >>> number('__import__("os")', field='w0[2]')
    Traceback (most recent call last):
    ...
    snake_common.errors.ConfigValueError: w0[2]: '__import__("os")' is not a number or an
    arithmetic expression of numbers and pi
    >>> number('(-2)**0.5', field='w0[2]')
    Traceback (most recent call last):
    ...
    snake_common.errors.ConfigValueError: w0[2]: '(-2)**0.5' is not a real number
"""
import ast
import math
import operator
import os

from snake_common.errors import ConfigValueError

_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
           ast.Div: operator.truediv, ast.Pow: operator.pow}
_UNARY = {ast.UAdd: operator.pos, ast.USub: operator.neg}


def _evaluate(node):
    if isinstance(node, ast.Expression):
        return _evaluate(node.body)
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
            and not isinstance(node.value, bool):
        return float(node.value)
    if isinstance(node, ast.Name) and node.id == 'pi':
        return math.pi
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        return _BINARY[type(node.op)](_evaluate(node.left), _evaluate(node.right))
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        return _UNARY[type(node.op)](_evaluate(node.operand))
    raise ValueError('unsupported')      # internal: caught just below


def number(value, field='value'):
    """``value`` (a YAML number or expression string) as a finite float; errors name ``field``."""
    if isinstance(value, bool):
        raise ConfigValueError(f'{field}: {value!r} is not a number')
    if isinstance(value, (int, float)):
        result = float(value)
    elif isinstance(value, str):
        try:
            result = _evaluate(ast.parse(value.strip(), mode='eval'))
        except (ValueError, SyntaxError, ZeroDivisionError, OverflowError):
            raise ConfigValueError(f'{field}: {value!r} is not a number or an arithmetic '
                                   f'expression of numbers and pi') from None
    else:
        raise ConfigValueError(f'{field}: {value!r} is not a number')
    if isinstance(result, complex):     # a negative number to a fractional power
        raise ConfigValueError(f'{field}: {value!r} is not a real number')
    if not math.isfinite(result):
        raise ConfigValueError(f'{field}: {value!r} is not finite')
    return result


def numbers(values, field='values', length=None):
    """Return a list of :func:`number` s; ``length`` (if given) is checked, naming ``field``."""
    if not isinstance(values, (list, tuple)):
        raise ConfigValueError(f'{field}: expected a list, got {values!r}')
    if length is not None and len(values) != length:
        raise ConfigValueError(
            f'{field}: expected {length} values, got {len(values)}: {values!r}')
    return [number(value, f'{field}[{index}]') for index, value in enumerate(values)]


def read_yaml(path, error_type, what):
    """
    Return the parsed YAML document at ``path``.

    An unreadable file or bad YAML raises ``error_type`` with a message naming ``what`` (e.g.
    ``'robot description'``) and the path.
    """
    import yaml
    path = os.fspath(path)
    try:
        with open(path, encoding='utf-8') as stream:
            return yaml.safe_load(stream)
    except OSError as error:
        raise error_type(f'cannot read {what} {path!r}: {error}') from None
    except yaml.YAMLError as error:
        raise error_type(f'{what} {path!r} is not valid YAML: {error}') from None


def read_yaml_section(path, key, error_type, what):
    """
    Return the mapping under the top-level ``key:`` of the YAML file at ``path``.

    See :func:`read_yaml`.
    """
    document = read_yaml(path, error_type, what)
    if not isinstance(document, dict) or not isinstance(document.get(key), dict):
        raise error_type(f'{what} {os.fspath(path)!r} has no top-level "{key}:" mapping')
    return document[key]

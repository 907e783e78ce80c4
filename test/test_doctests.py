"""
The examples in the docstrings run, and the modules that promise examples have some.

Every module of the project that holds a ``>>>`` example is run with :mod:`doctest`; a module
from which doctest collects fewer examples than its text has prompts (a typo in the prompt, an
example in a comment or in a docstring doctest does not see, such as a nested function's) fails,
as does any failing example, and the math modules must have examples at all.
"""
import doctest
import importlib
from test.test_package_graph import ALLOWED, project_modules, REPO_ROOT

import pytest

PATHS = project_modules(REPO_ROOT, list(ALLOWED))


def prompts_in_text(module):
    """
    Every ``>>>`` of the module's source: each must be the prompt of a collected example.

    One in a comment, after a typo or in a docstring doctest does not see is not.
    """
    with open(PATHS[module], encoding='utf-8') as stream:
        return stream.read().count('>>>')


def modules_with_examples():
    return [module for module in sorted(PATHS) if prompts_in_text(module) > 0]


MODULES = modules_with_examples()


def test_the_math_modules_carry_examples():
    for module in ('snake_control.kinematics', 'snake_control.cost', 'snake_control.law',
                   'snake_control.trajectory', 'snake_control.robot',
                   'snake_common.yaml_values', 'snake_common.config', 'msg_schemas.qos',
                   'snake_vision.lens', 'snake_vision.camera_info_yaml'):
        assert module in MODULES, f'{module} has no docstring example'


@pytest.mark.parametrize('module_name', MODULES)
def test_docstring_examples(module_name):
    module = importlib.import_module(module_name)
    collected = sum(len(test.examples) for test in doctest.DocTestFinder().find(module))
    in_text = prompts_in_text(module_name)
    assert collected == in_text, (f'{module_name}: doctest collects {collected} of the '
                                  f'{in_text} examples in its text')
    results = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert results.attempted == collected > 0, f'{module_name}: its examples were not run'
    assert results.failed == 0, f'{module_name}: {results.failed} example(s) failed'

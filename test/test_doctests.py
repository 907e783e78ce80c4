"""The examples in the docstrings run, and the modules that promise examples have some.

Every module of the project that holds a ``>>>`` example is run with :mod:`doctest`; a module
whose text has examples but from which doctest collects none (a typo in the prompt, an example
in a comment) fails, as does any failing example.
"""
import doctest
import importlib
import os

import pytest

from test.test_package_graph import ALLOWED, REPO_ROOT, project_modules


def modules_with_examples():
    found = []
    for module, path in sorted(project_modules(REPO_ROOT, list(ALLOWED)).items()):
        with open(path, encoding='utf-8') as stream:
            if '>>> ' in stream.read():
                found.append(module)
    return found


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
    results = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert results.attempted > 0, f'{module_name}: its examples were not collected'
    assert results.failed == 0, f'{module_name}: {results.failed} example(s) failed'

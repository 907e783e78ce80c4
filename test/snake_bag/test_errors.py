"""
One base for the bag errors.

Every exception class the package defines derives from BagError, so a tool that catches BagError
prints one line for any of them.
"""
import importlib
import inspect
import pkgutil

import snake_bag
from snake_bag.errors import BagError


def test_every_error_class_of_the_package_derives_from_bag_error():
    found = []
    for module_info in pkgutil.iter_modules(snake_bag.__path__):
        module = importlib.import_module(f'snake_bag.{module_info.name}')
        for name, value in vars(module).items():
            if (inspect.isclass(value) and issubclass(value, BaseException)
                    and value.__module__.startswith('snake_bag')):
                found.append(value)
                assert issubclass(value, BagError), f'{value.__module__}.{name}'
    assert len(set(found)) >= 8


def test_errors_callers_caught_as_value_error_still_are():
    from snake_bag.errors import MetadataError, PlaybackError, RecorderConfigError, RerunError
    for error in (MetadataError, PlaybackError, RecorderConfigError, RerunError):
        assert issubclass(error, ValueError)

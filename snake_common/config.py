"""
Where the package's configuration files are, and the one rule that turns a reference into a file.

The configuration folder is the first of these that exists:

1. the repository's ``config/`` beside the Python packages (a source checkout or an editable
   install), so that an edited YAML takes effect at once;
2. ``<prefix>/share/redundant_snake/config`` of the prefix this package is installed in (colcon's
   ``install/redundant_snake``, or a venv): found from this file's own place
   (``<prefix>/lib/pythonX.Y/site-packages/snake_common/config.py``), so no environment variable
   is needed;
3. ``<prefix>/share/redundant_snake/config`` for each prefix of ``AMENT_PREFIX_PATH`` (what the
   ament index would answer), for an install whose Python files live elsewhere.

Every "name or path" value of the project (a robot, a joint table, a scenario, an experiment, a
trajectory file, a node's config file) is resolved by :func:`resolve_config`:

- an absolute path is taken as it is;
- a reference with a directory part (``../robots/seven_link.yaml``, ``./my_robot.yaml``) is a
  path relative to the file that holds the reference (for a command-line option or a ROS
  parameter: the current directory);
- a bare reference (``seven_link``, ``seven_link_joints.yaml``, ``case2``) names a file in
  ``config/<folder>/``, with ``.yaml`` added when it has no YAML suffix; where no such file is
  shipped but one of that name stands beside the referring file, that one is taken.  Where both
  exist (a user's copy of a shipped file under the same name), the reference is ambiguous and is
  refused: ``./name.yaml`` names the copy.
"""
import os

PACKAGE = 'redundant_snake'
_PACKAGE_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
_YAML_SUFFIXES = ('.yaml', '.yml')


class ConfigError(ValueError):
    """A configuration file that cannot be found or read; the message names it."""


def config_candidates():
    """Return the folders :func:`config_dir` looks in, in order (module docstring)."""
    share = os.path.join('share', PACKAGE, 'config')
    # <prefix>/lib/pythonX.Y/site-packages/ -> <prefix>
    installed_prefix = os.path.dirname(os.path.dirname(os.path.dirname(_PACKAGE_ROOT)))
    candidates = [os.path.join(_PACKAGE_ROOT, 'config'), os.path.join(installed_prefix, share)]
    for prefix in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep):
        if prefix:
            candidates.append(os.path.join(prefix, share))
    return candidates


def config_dir():
    """
    Return the directory holding ``robots/``, ``scenarios/`` and the nodes' parameter files.

    :class:`ConfigError` lists where it looked when none of the places exists.
    """
    candidates = config_candidates()
    for candidate in candidates:
        if os.path.isdir(os.path.join(candidate, 'robots')):
            return candidate
    raise ConfigError(f'the configuration of {PACKAGE} is not installed: none of '
                      f'{", ".join(candidates)} exists')


def config_path(*parts):
    """
    Return the absolute path of ``parts`` inside :func:`config_dir`.

    E.g. ``config_path('robots', 'seven_link.yaml')``.
    """
    return os.path.join(config_dir(), *parts)


def shipped_names(folder):
    """Names (without ``.yaml``) of the files shipped in ``config/<folder>``, sorted."""
    try:
        entries = os.listdir(config_path(folder))
    except OSError:
        return []
    return sorted(os.path.splitext(name)[0] for name in entries if name.endswith(_YAML_SUFFIXES))


def resolve_config(reference, folder, relative_to=None, field='reference'):
    """
    Return the absolute path of the file that ``reference`` names (module docstring: the rule).

    ``folder`` is the sub-folder of ``config/`` for bare names; ``relative_to`` the folder of
    the referring file (``None``: the current directory).  The file must exist; otherwise
    :class:`ConfigError` names ``field``, the reference, where it was looked for and the names
    shipped in ``config/<folder>``.

    >>> os.path.basename(resolve_config('seven_link', 'robots'))
    'seven_link.yaml'
    >>> resolve_config('no_such_robot', 'robots', field='robot')  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    snake_common.config.ConfigError: robot: 'no_such_robot' is not a file
    (looked for .../robots/no_such_robot.yaml); shipped: eight_link, seven_link
    """
    if not isinstance(reference, str) or not reference.strip():
        raise ConfigError(f'{field}: expected a name or a path, got {reference!r}')
    reference = os.path.expanduser(reference.strip())
    base = os.path.abspath(relative_to if relative_to is not None else os.getcwd())
    if os.path.isabs(reference):
        candidates = [reference]
    elif os.path.dirname(reference):
        candidates = [os.path.join(base, reference)]
    else:
        name = reference if reference.endswith(_YAML_SUFFIXES) else reference + '.yaml'
        candidates = [config_path(folder, name), os.path.join(base, reference)]
    found = [os.path.abspath(candidate) for candidate in candidates if os.path.isfile(candidate)]
    if len(found) == 2 and not os.path.samefile(*found):
        raise ConfigError(f'{field}: {reference!r} is ambiguous: both {found[0]} (shipped) and '
                          f'{found[1]} exist; write ./{reference} for the second or a full path')
    if found:
        return found[0]
    shipped = ', '.join(shipped_names(folder)) or 'none'
    raise ConfigError(f'{field}: {reference!r} is not a file (looked for {candidates[0]}); '
                      f'shipped: {shipped}')

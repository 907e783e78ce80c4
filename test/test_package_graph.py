"""
The package graph: which package may import which, no cycle, and pure model modules.

The imports are read from the source (every ``import`` statement, also those inside functions,
which is where the project puts its heavy imports), not by importing anything.  ``ALLOWED`` is
the rule the README's diagram shows; a new arrow between packages must be added here on purpose.
"""
import ast
import os

import pytest

REPO_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: package -> the project's packages it may import (besides itself)
ALLOWED = {
    'snake_common': set(),
    'msg_schemas': set(),
    'snake_control': {'snake_common', 'msg_schemas'},
    'snake_driver': {'snake_common', 'msg_schemas', 'snake_control'},
    'snake_vision': {'snake_common', 'msg_schemas', 'snake_control'},
    'snake_bag': {'snake_common', 'msg_schemas', 'snake_control', 'snake_vision'},
    'snake_sim': {'snake_common', 'msg_schemas', 'snake_control', 'snake_driver', 'snake_vision'},
    'snake_view': {'snake_common', 'msg_schemas', 'snake_control', 'snake_vision', 'snake_sim'},
    'snake_graph': {'snake_common', 'msg_schemas', 'snake_control', 'snake_driver',
                    'snake_vision', 'snake_bag', 'snake_sim', 'snake_view'},
    'snake_tune': {'snake_common', 'msg_schemas', 'snake_control', 'snake_bag', 'snake_sim',
                   'snake_graph'},
    'snake_cli': {'snake_common', 'msg_schemas', 'snake_control', 'snake_driver', 'snake_vision',
                  'snake_bag', 'snake_sim', 'snake_graph', 'snake_view', 'snake_tune'},
}

#: modules that must stay free of ROS, plotting and hardware libraries: the model, the law, the
#: cost, the trajectories and the controller's logic; the driver's protocol, units and checks
PURE_MODULES = ('snake_control.robot', 'snake_control.kinematics', 'snake_control.cost',
                'snake_control.law', 'snake_control.trajectory', 'snake_control.simulation',
                'snake_control.scenario', 'snake_control.controller_core',
                'snake_control.controller_params',
                'snake_driver.errors', 'snake_driver.units', 'snake_driver.control_table',
                'snake_driver.command', 'snake_driver.protocol', 'snake_driver.settings',
                'snake_driver.diagnostics', 'snake_driver.joint_table',
                'snake_driver.wire_budget', 'snake_sim.closed_loop', 'snake_tune.estimates')
#: what a pure module must not reach, directly or through the project's modules it imports
IMPURE_ROOTS = ('rclpy', 'matplotlib', 'ament_index_python', 'rcl_interfaces', 'cv2',
                'dynamixel_sdk', 'serial')


def module_imports(path, module):
    """Absolute names of every module that the file at ``path`` (module ``module``) imports."""
    with open(path, encoding='utf-8') as stream:
        tree = ast.parse(stream.read(), path)
    package_parts = module.split('.')[:-1] if not path.endswith('__init__.py') \
        else module.split('.')
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package_parts[:len(package_parts) - node.level + 1]
                prefix = '.'.join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module
            names.add(prefix)
            # ``from pkg import module`` imports pkg.module when that is a module
            names.update(f'{prefix}.{alias.name}' for alias in node.names)
    return names


def project_modules(root, packages):
    """Return {module name: file path} of every module of ``packages`` under ``root``."""
    modules = {}
    for package in packages:
        for directory, _, files in os.walk(os.path.join(root, package)):
            for name in files:
                if not name.endswith('.py'):
                    continue
                path = os.path.join(directory, name)
                parts = os.path.relpath(path, root)[:-3].split(os.sep)
                if parts[-1] == '__init__':
                    parts = parts[:-1]
                modules['.'.join(parts)] = path
    return modules


def import_graph(root, packages):
    """
    Return two maps of the modules of ``packages``.

    {module: set of the project's modules it imports} and {module: other imported names}.
    """
    modules = project_modules(root, packages)
    internal, external = {}, {}
    for module, path in modules.items():
        names = module_imports(path, module)
        internal[module] = {name for name in names if name in modules and name != module}
        external[module] = {name for name in names if name.split('.')[0] not in packages}
    return internal, external


def package_edges(internal):
    """Return {(importing package, imported package): [an import that makes the edge]}."""
    edges = {}
    for module, imported in internal.items():
        for name in imported:
            source, target = module.split('.')[0], name.split('.')[0]
            if source != target:
                edges.setdefault((source, target), []).append(f'{module} -> {name}')
    return edges


def find_cycle(edges):
    """Return a list of packages forming a cycle in ``edges`` (pairs), or ``None``."""
    graph = {}
    for source, target in edges:
        graph.setdefault(source, set()).add(target)
    state = {}

    def visit(node, trail):
        state[node] = 'open'
        for successor in sorted(graph.get(node, ())):
            if state.get(successor) == 'open':
                return trail[trail.index(successor):] + [successor]
            if successor not in state:
                cycle = visit(successor, trail + [successor])
                if cycle:
                    return cycle
        state[node] = 'done'
        return None

    for node in sorted(graph):
        if node not in state:
            cycle = visit(node, [node])
            if cycle:
                return cycle
    return None


def forbidden_edges(edges, allowed):
    """Return the edges that ``allowed`` does not permit, each with the imports that make it."""
    return {edge: where for edge, where in edges.items()
            if edge[1] not in allowed.get(edge[0], set())}


def impure_reach(module, internal, external, roots=IMPURE_ROOTS):
    """``[(path of modules, impure name)]`` for every impure import reachable from ``module``."""
    found, seen, stack = [], set(), [[module]]
    while stack:
        trail = stack.pop()
        current = trail[-1]
        if current in seen:
            continue
        seen.add(current)
        for name in sorted(external.get(current, ())):
            if name.split('.')[0] in roots:
                found.append((' -> '.join(trail), name))
        stack.extend(trail + [name] for name in sorted(internal.get(current, ())))
    return found


@pytest.fixture(scope='module')
def project_graph():
    return import_graph(REPO_ROOT, list(ALLOWED))


def test_every_package_of_the_tree_is_in_the_rule():
    on_disk = {name for name in os.listdir(REPO_ROOT)
               if os.path.isfile(os.path.join(REPO_ROOT, name, '__init__.py'))
               and name not in ('test', 'bench')}
    assert on_disk == set(ALLOWED)


def test_packages_import_only_what_the_rule_allows(project_graph):
    internal, _ = project_graph
    assert forbidden_edges(package_edges(internal), ALLOWED) == {}


def test_the_package_graph_has_no_cycle(project_graph):
    internal, _ = project_graph
    assert find_cycle(package_edges(internal)) is None


def test_the_rule_itself_has_no_cycle():
    assert find_cycle({(source, target) for source, targets in ALLOWED.items()
                       for target in targets}) is None


@pytest.mark.parametrize('module', PURE_MODULES)
def test_pure_modules_reach_no_ros_plotting_or_hardware_library(project_graph, module):
    internal, external = project_graph
    assert module in internal, f'{module} is not a module of the project'
    assert impure_reach(module, internal, external) == []


def _write_tree(root, files):
    for relative, text in files.items():
        path = os.path.join(root, relative)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, 'w', encoding='utf-8') as stream:
            stream.write(text)


def test_the_checks_see_a_cycle_made_by_an_import_inside_a_function(tmp_path):
    _write_tree(tmp_path, {
        'low/__init__.py': '',
        'low/core.py': 'def later():\n    from high.tool import run\n    return run\n',
        'high/__init__.py': '',
        'high/tool.py': 'from low import core\n\ndef run():\n    return core\n',
    })
    internal, _ = import_graph(str(tmp_path), ['low', 'high'])
    edges = package_edges(internal)
    assert find_cycle(edges) in (['high', 'low', 'high'], ['low', 'high', 'low'])
    assert set(forbidden_edges(edges, {'low': set(), 'high': {'low'}})) == {('low', 'high')}


def test_the_checks_see_a_relative_import_and_an_impure_module_two_steps_away(tmp_path):
    _write_tree(tmp_path, {
        'model/__init__.py': '',
        'model/law.py': 'from .helpers import shape\n',
        'model/helpers.py': 'from model import plotting\nshape = 1\n',
        'model/plotting.py': 'import matplotlib.pyplot as plt\n',
    })
    internal, external = import_graph(str(tmp_path), ['model'])
    assert internal['model.law'] == {'model.helpers'}
    assert impure_reach('model.law', internal, external) == [
        ('model.law -> model.helpers -> model.plotting', 'matplotlib.pyplot')]

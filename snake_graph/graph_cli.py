"""
``snake graph CONFIG``: the hardware node graph of a robot from a YAML, supervised.

    snake graph config/graph/robot.yaml                  # the real robot, until Ctrl-C
    snake graph config/graph/sim.yaml --duration 60      # the simulated stand-in, 60 s
    snake graph sim                                      # the same: a name in config/graph

The YAML names the nodes to start (any subset of driver, vision, controller, recorder, and sim
for a simulated stand-in), each with its params file (``/**: ros__parameters:`` form; a path
relative to the YAML's folder), parameters set on top of it, and a supervision policy on top of
the defaults (config/supervision.yaml or the YAML's ``supervision:``); a ``namespace`` for the
robot's nodes and a ``run_dir`` for params, logs and the bag (relative to the working directory;
``--out`` overrides it).  ``{run_dir}`` in a string parameter is the run folder::

    namespace: /
    run_dir: runs/robot
    nodes:
      driver: {params: ../driver/driver_params.yaml, supervision: {on_failure: stop}}
      controller: {params: ../controller.yaml, parameters: {autostart: false}}

Each process is supervised (docs/supervision.md): exits and hangs are printed as they happen and
handled by the node's policy.  Ctrl-C (or the end of ``--duration``) stops the graph, controller
first, and exits with 0; a stop decision of a policy exits with 1.
"""
import os
import sys
import time
import traceback

#: the nodes ``snake graph`` can start, in start order (the simulated robot first: its pty)
GRAPH_NODES = ('sim', 'recorder', 'driver', 'vision', 'controller')
#: the fields of one node's entry
NODE_FIELDS = ('params', 'parameters', 'supervision', 'host')
#: the top-level fields of a graph YAML
GRAPH_FIELDS = ('namespace', 'run_dir', 'supervision', 'hosts', 'nodes')
#: the fields of one host's entry
HOST_FIELDS = ('address',)


class GraphConfig:
    """
    A parsed graph YAML: namespace, run folder, per node its params and policies.

    ``nodes``: name -> {'params': path or None, 'parameters': dict}; ``policies`` as
    :func:`~snake_graph.supervision.load_policies` returns them.
    """

    def __init__(self, namespace, run_dir, nodes, policies, source, hosts=None):
        self.namespace, self.run_dir, self.nodes = namespace, run_dir, nodes
        self.policies, self.source = policies, source
        #: host name -> IPv4 address, in the YAML's order ({} for a graph on one machine)
        self.hosts = dict(hosts or {})

    def nodes_of(self, host):
        """Return the names of the nodes placed on ``host`` (all of them without hosts)."""
        return [name for name, node in self.nodes.items()
                if host is None or node.get('host') == host]

    def peers_of(self, host):
        """Return the addresses of the hosts other than ``host``."""
        return [address for name, address in self.hosts.items() if name != host]


def load_graph_config(path):
    """
    Return the :class:`GraphConfig` of the YAML at ``path``; errors name field and value.

    ``path`` may also be the name of a file in config/graph (``robot``, ``sim``).
    """
    from snake_common.yaml_values import read_yaml
    from snake_graph.errors import GraphError
    from snake_graph.graph import check_namespace
    from snake_graph.supervision import load_policies, policy_for, policy_from_mapping

    from snake_common.config import config_path
    shipped = config_path('graph', f'{path}.yaml')
    if not os.path.exists(path) and os.path.isfile(shipped):     # a name: robot, sim
        path = shipped
    path = os.path.abspath(path)
    where = os.path.relpath(path)
    document = read_yaml(path, GraphError, 'graph config')
    if not isinstance(document, dict):
        raise GraphError(f'{where}: {document!r} is not a mapping with nodes:')
    for field in document:
        if field not in GRAPH_FIELDS:
            raise GraphError(f'{where}: {field}: unknown field (known: {", ".join(GRAPH_FIELDS)})')
    folder = os.path.dirname(path)
    try:
        namespace = check_namespace(document.get('namespace', '/'))
    except GraphError as error:
        raise GraphError(f'{where}: namespace: {error}') from None
    run_dir = document.get('run_dir') or os.path.join(
        'runs', time.strftime('%Y%m%d-%H%M%S') + '_graph')
    if not isinstance(run_dir, str):
        raise GraphError(f'{where}: run_dir: {run_dir!r} is not a path')
    supervision = document.get('supervision')
    if isinstance(supervision, str):
        supervision = os.path.join(folder, supervision)
    policies = dict(load_policies(supervision))
    nodes = document.get('nodes')
    if not isinstance(nodes, dict) or not nodes:
        raise GraphError(f'{where}: nodes: {nodes!r} is not a mapping of node names (any of '
                         f'{", ".join(GRAPH_NODES)}) to their settings')
    hosts = load_hosts(document.get('hosts'), where)
    parsed = {}
    for name, entry in nodes.items():
        if name not in GRAPH_NODES:
            raise GraphError(f'{where}: nodes.{name}: unknown node (known: '
                             f'{", ".join(GRAPH_NODES)})')
        entry = {} if entry is None else entry
        if not isinstance(entry, dict):
            raise GraphError(f'{where}: nodes.{name}: {entry!r} is not a mapping of '
                             f'{", ".join(NODE_FIELDS)}')
        for field in entry:
            if field not in NODE_FIELDS:
                raise GraphError(f'{where}: nodes.{name}.{field}: unknown field (known: '
                                 f'{", ".join(NODE_FIELDS)})')
        params = entry.get('params')
        if params is not None:
            if not isinstance(params, str):
                raise GraphError(f'{where}: nodes.{name}.params: {params!r} is not a path')
            params = os.path.normpath(os.path.join(folder, params))
            if not os.path.isfile(params):
                raise GraphError(f'{where}: nodes.{name}.params: {params!r} does not exist')
        parameters = entry.get('parameters') or {}
        if not isinstance(parameters, dict):
            raise GraphError(f'{where}: nodes.{name}.parameters: {parameters!r} is not a '
                             'mapping of parameter names to values')
        if entry.get('supervision') is not None:
            policies[name] = policy_from_mapping(
                entry['supervision'], policy_for(policies, name),
                f'{where}: nodes.{name}.supervision')
        host = entry.get('host')
        if hosts and host is None:
            raise GraphError(f'{where}: nodes.{name}.host: missing (the graph has hosts: '
                             f'{", ".join(hosts)})')
        if hosts and host not in hosts:
            raise GraphError(f'{where}: nodes.{name}.host: {host!r} is not a host of hosts: '
                             f'({", ".join(hosts)})')
        if not hosts and host is not None:
            raise GraphError(f'{where}: nodes.{name}.host: {host!r} but the graph has no hosts:')
        parsed[name] = {'params': params, 'parameters': dict(parameters), 'host': host}
    if 'sim' in parsed and 'port_link' not in parsed['sim']['parameters']:
        raise GraphError(f'{where}: nodes.sim.parameters.port_link: missing (where the driver '
                         'finds the simulated motor bus, e.g. "{run_dir}/motor_bus")')
    if hosts and 'sim' in parsed and 'driver' in parsed and \
            parsed['sim']['host'] != parsed['driver']['host']:
        raise GraphError(f'{where}: nodes.driver.host: {parsed["driver"]["host"]!r}: the driver '
                         f'reaches the simulated motor bus (a pty) only on the host of sim, '
                         f'{parsed["sim"]["host"]!r}')
    return GraphConfig(namespace, run_dir, parsed, policies, path, hosts)


def load_hosts(hosts, where):
    """
    Return ``{host name: IPv4 address}`` of a graph YAML's ``hosts:`` (``{}`` when absent).

    >>> load_hosts({'camera': {'address': '10.77.0.1'}, 'robot': {'address': '10.77.0.2'}}, 'g')
    {'camera': '10.77.0.1', 'robot': '10.77.0.2'}
    >>> load_hosts({'camera': {'address': 'cam.local'}}, 'g')
    Traceback (most recent call last):
    ...
    snake_graph.errors.GraphError: g: hosts.camera.address: 'cam.local' is not an IPv4 address
    """
    import ipaddress

    from snake_graph.errors import GraphError
    if hosts is None:
        return {}
    if not isinstance(hosts, dict) or not hosts:
        raise GraphError(f'{where}: hosts: {hosts!r} is not a mapping of host names to '
                         '{address: ...}')
    parsed = {}
    for name, entry in hosts.items():
        if not isinstance(name, str) or not name.isidentifier():
            raise GraphError(f'{where}: hosts.{name}: a host name is a word (letters, digits, _)')
        if not isinstance(entry, dict) or set(entry) - set(HOST_FIELDS):
            raise GraphError(f'{where}: hosts.{name}: {entry!r} is not a mapping of '
                             f'{", ".join(HOST_FIELDS)}')
        address = entry.get('address')
        try:
            # a literal address: rmw refuses a participant whose peer does not resolve
            parsed_address = ipaddress.IPv4Address(address)
        except (ValueError, TypeError):
            raise GraphError(f'{where}: hosts.{name}.address: {address!r} is not an IPv4 '
                             'address') from None
        if parsed_address.is_unspecified or parsed_address.is_loopback or \
                parsed_address.is_multicast or parsed_address == ipaddress.IPv4Address(
                    '255.255.255.255'):
            raise GraphError(f'{where}: hosts.{name}.address: {address!r} is not the address '
                             'of a host (unspecified, loopback, multicast or broadcast)')
        parsed[name] = str(parsed_address)
    if len(set(parsed.values())) != len(parsed):
        raise GraphError(f'{where}: hosts: two hosts have one address: {parsed}')
    return parsed


def params_values(path, name):
    """Return the ``ros__parameters`` of the params file at ``path`` ({} for None)."""
    from snake_common.yaml_values import read_yaml_section
    from snake_graph.errors import GraphError
    if path is None:
        return {}
    section = read_yaml_section(path, '/**', GraphError, f'nodes.{name}.params')
    values = section.get('ros__parameters')
    if not isinstance(values, dict):
        raise GraphError(f'nodes.{name}.params {path!r} has no "/**: ros__parameters:" mapping')
    return dict(values)


def with_run_dir(values, run_dir):
    """
    Return ``values`` with ``{run_dir}`` in every string replaced by ``run_dir``.

    >>> with_run_dir({'port': '{run_dir}/motor_bus', 'rate': 1.0}, '/tmp/r')
    {'port': '/tmp/r/motor_bus', 'rate': 1.0}
    """
    return {key: value.replace('{run_dir}', run_dir) if isinstance(value, str) else value
            for key, value in values.items()}


def hardware_graph_class():
    """Return the :class:`~snake_graph.graph.ProcessGraph` of ``snake graph`` (rclpy lazily)."""
    from snake_common import stop_signals
    import yaml
    from snake_graph.graph import (graph_environment, GraphObserver, print_event, process_key,
                                   ProcessGraph, ros_environment, STOP_ORDER)

    class HardwareGraph(ProcessGraph):
        """The nodes of one :class:`GraphConfig`, started, supervised and stopped."""

        def __init__(self, config, run_dir=None, domain_id=None, on_event=print_event,
                     host=None, network=None):
            """
            Start ``host``'s nodes (None: every node), or every host's in ``network``.

            ``network``: a created :class:`~snake_graph.netns.HostNetwork` whose namespaces
            stand for the hosts; this process then watches from ``host``'s namespace.
            """
            env = ros_environment(domain_id)
            if config.hosts:
                from snake_common.config import config_path
                env['FASTRTPS_DEFAULT_PROFILES_FILE'] = config_path('fastdds_profile_hosts.xml')
                env['ROS_STATIC_PEERS'] = ';'.join(config.peers_of(host))
                env.pop('ROS_LOCALHOST_ONLY', None)       # it would override the peers
            super().__init__(run_dir or config.run_dir, env, config.policies, on_event)
            self.config, self.host, self.network = config, host, network
            local = config.nodes_of(None if network is not None else host)
            self.keys = {name: process_key(config.namespace, name) if name != 'recorder'
                         else name for name in local}
            self.values = {}
            for name, node in config.nodes.items():
                values = {**params_values(node['params'], name), **node['parameters']}
                if name == 'recorder':
                    values.setdefault('output', os.path.join(self.run_dir, 'bag'))
                    if not values['output']:
                        values['output'] = os.path.join(self.run_dir, 'bag')
                self.values[name] = with_run_dir(values, self.run_dir)

        def recorder_output(self):
            return self.values['recorder']['output'] if 'recorder' in self.values else None

        def launch(self, key):
            if not self.config.hosts:
                return [], {}
            from snake_graph.netns import in_namespace
            host = self.config.nodes[self.split_key(key)[1]]['host']
            changes = {'ROS_STATIC_PEERS': ';'.join(self.config.peers_of(host))}
            if self.network is None:
                return [], changes
            return in_namespace(self.network.namespace(host), []), changes

        def write_params_file(self, key, extra=None):
            name = self.split_key(key)[1]
            path = os.path.join(self.run_dir, 'params', f'{key.replace("/", "_")}.yaml')
            with open(path, 'w', encoding='utf-8') as stream:
                values = {**self.values[name], **(extra or {})}
                yaml.safe_dump({'/**': {'ros__parameters': values}}, stream, sort_keys=False)
            return path

        def start(self, timeout=60.0):
            """Start the nodes (the simulated robot first, until its pty link exists)."""
            self.clean_shared_memory()
            # The observer's participant takes its settings from the environment when it is
            # made: the graph's, for that moment only (this process may run other code after).
            # A stop signal waits until it is made (a half-made one would be left unclosed).
            with stop_signals.deferred(), graph_environment(self.env):
                self.observer = GraphObserver(
                    self.env['ROS_DOMAIN_ID'],
                    ('head_pose', 'joint_states', 'joint_velocity_command', 'diagnostics'),
                    (self.config.namespace,),
                    None if self.network is None else self.network.namespace(self.host))
            for name in GRAPH_NODES:
                if name not in self.keys:
                    continue
                self.start_process(self.keys[name])
                if name == 'sim':
                    link = self.values['sim']['port_link']
                    self.wait_for(lambda: os.path.islink(link), timeout,
                                  f'the simulated motor bus {link}')

        def run(self, duration=None):
            """Supervise until ``duration`` [s] has passed (None: until Ctrl-C)."""
            if duration is None:
                self.wait_for(lambda: False, float('inf'), 'Ctrl-C')
            end = time.monotonic() + duration
            self.wait_for(lambda: time.monotonic() >= end, duration + 10.0, 'the end of the run')

        def stop(self):
            """Stop every node, controller first; return key -> exit code."""
            stop_signals.stopping()          # a signal from now on does not break the stop off
            codes = {}
            for name in (*STOP_ORDER, 'recorder'):
                key = self.keys.get(name)
                if key is not None and key in self.processes:
                    codes[key] = self.stop_process(key)
            if self.observer is not None:
                self.observer.close()
                self.observer = None
            return codes

    return HardwareGraph


def host_network(config, args):
    """
    Return the :class:`~snake_graph.netns.HostNetwork` of ``--netns`` (not yet created), or None.

    Errors (no hosts, not root, an unknown ``--host``) as :class:`GraphError`.
    """
    from snake_graph.errors import GraphError
    from snake_graph.netns import HostNetwork, namespaces_available
    if args.host is not None and args.host not in config.hosts:
        raise GraphError(f'--host: {args.host!r} is not a host of {config.source} (hosts: '
                         f'{", ".join(config.hosts) or "none"})')
    if not args.netns:
        if args.netns_prefix is not None:
            raise GraphError(f'--netns-prefix: {args.netns_prefix!r} without --netns')
        if config.hosts and args.host is None:
            raise GraphError(f'--host: {config.source} places its nodes on hosts '
                             f'({", ".join(config.hosts)}): say which one this machine is, or '
                             'give --netns to run every host in a network namespace here')
        if config.hosts and args.domain_id is None and not os.environ.get('ROS_DOMAIN_ID'):
            raise GraphError('--domain-id: the hosts must share one ROS domain: give the same '
                             '--domain-id (or ROS_DOMAIN_ID) on every host')
        return None
    if not config.hosts:
        raise GraphError(f'--netns: {config.source} has no hosts:')
    available, why = namespaces_available()
    if not available:
        raise GraphError(f'--netns: {why}')
    from snake_graph.netns import remove_stale
    for name in remove_stale():
        print(f'snake graph: removed the network namespace {name} of a killed run',
              file=sys.stderr)
    prefix = args.netns_prefix or f'sn{os.getpid():07d}'
    return HostNetwork(config.hosts, prefix)


def run(args):
    from snake_common.stop_signals import interruption
    try:
        return run_command(args)
    except KeyboardInterrupt as error:  # Ctrl-C, SIGTERM or SIGHUP before any node was started
        print(f'snake graph: {interruption(error)[0]} before any node started: nothing to stop',
              file=sys.stderr)
        return 0


def run_command(args):
    from snake_common import stop_signals
    from snake_graph.errors import GraphError
    try:
        config = load_graph_config(args.config)
        network = host_network(config, args)
        host = args.host or (next(iter(config.hosts)) if network is not None else None)
    except GraphError as error:
        print(f'snake graph: {error}', file=sys.stderr)
        return 2
    if network is None:
        return run_graph(config, args, host, None)
    # A stop signal from here on ends in the finally below (the namespaces are removed)
    try:
        try:
            network.create()
        except GraphError as error:
            print(f'snake graph: --netns: {error}', file=sys.stderr)
            return 2
        print('snake graph: hosts as network namespaces: ' + ', '.join(
            f'{name} {network.address(name)} in {network.namespace(name)}'
            for name in config.hosts), flush=True)
        return run_graph(config, args, host, network)
    finally:
        stop_signals.stopping()         # the namespaces go, whatever arrives meanwhile
        errors = network.remove()
        for error in errors:
            print(f'snake graph: removing a network namespace: {error}', file=sys.stderr)


def run_graph(config, args, host, network):
    """
    Run the graph of ``config`` on ``host`` (or every host in ``network``); exit code.

    Whatever ends the run (a stop signal, ``--duration``, a policy's stop, a bug), the graph is
    stopped, controller first, and a stop signal meanwhile does not break that off.  The first
    stop signal may also arrive while an error is being handled: the outer ``try`` catches it.
    """
    from snake_common import stop_signals
    from snake_common.stop_signals import interruption
    from snake_graph.errors import GraphError
    try:
        graph = hardware_graph_class()(config, run_dir=args.out, domain_id=args.domain_id,
                                       host=host, network=network)
    except GraphError as error:
        print(f'snake graph: {error}', file=sys.stderr)
        return 2
    where = '' if host is None else (f' on host {host}' if network is None else
                                     f' on every host, watched from {host}')
    print(f'snake graph: {", ".join(graph.keys.values())} in {config.namespace}{where}; run '
          f'folder {graph.run_dir}', flush=True)
    code = None
    try:
        try:
            graph.start()
            print('snake graph: started; supervising (Ctrl-C stops, controller first)',
                  flush=True)
            graph.run(args.duration)
            code = 0
            stop_signals.stopping()
            print(f'snake graph: --duration {args.duration:g} s reached: stopping the graph, '
                  'controller first', flush=True)
        except GraphError as error:
            code = 1
            stop_signals.stopping()
            print(f'snake graph: {error}', file=sys.stderr)
        except KeyboardInterrupt as error:      # Ctrl-C, or SIGTERM / SIGHUP (Terminated)
            code = 0
            stop_signals.stopping()
            print(f'snake graph: {interruption(error)[0]}: stopping the graph, controller first',
                  file=sys.stderr, flush=True)
        except Exception:     # noqa: B902 - a bug must not leave the robot's nodes running
            code = 1
            stop_signals.stopping()
            traceback.print_exc()
            print('snake graph: unexpected error: stopping the graph, controller first',
                  file=sys.stderr)
    except KeyboardInterrupt as error:          # the first stop signal, during an except above
        stop_signals.stopping()
        print(f'snake graph: {interruption(error)[0]}: stopping the graph, controller first',
              file=sys.stderr, flush=True)
        code = 0 if code is None else code
    codes = graph.stop()
    print(f'snake graph: stopped: exit codes {codes}', flush=True)
    return code


def add_parser(subparsers):
    parser = subparsers.add_parser(
        'graph', help="start a robot's node graph from a YAML, supervised, until Ctrl-C",
        description=__doc__.split('\n\n')[0])
    parser.add_argument('config', help='graph YAML, e.g. config/graph/robot.yaml')
    parser.add_argument('--duration', type=float, default=None,
                        help='seconds to run (default: until Ctrl-C)')
    parser.add_argument('--out', default=None, help="run folder (default: the YAML's run_dir)")
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS_DOMAIN_ID for the graph (default: ROS_DOMAIN_ID or random; '
                             'over several hosts give every host the same)')
    parser.add_argument('--host', default=None,
                        help='with hosts: in the YAML: the host this machine is (its nodes are '
                             'started, the others found at their addresses)')
    parser.add_argument('--netns', action='store_true',
                        help="with hosts: every host's nodes here, each host a network "
                             'namespace on a private LAN made for the run and removed after it '
                             '(root; for tests and the demo); watched from --host (default: '
                             'the first host)')
    parser.add_argument('--netns-prefix', default=None,
                        help='--netns: name prefix of the namespaces (default: sn and the pid '
                             'in 7 digits)')
    parser.set_defaults(func=run)

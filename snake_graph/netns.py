"""
Network namespaces as hosts: a private LAN on this machine for the multi-host graph and its test.

:class:`HostNetwork` creates one network namespace per host and one for a bridge, and joins each
host to the bridge with a veth pair:

    <prefix>br:  br0 --+-- v1 <-> eth0 in <prefix>1   (the first host's address)/24
                       +-- v2 <-> eth0 in <prefix>2   (the second's) ...

Nothing is created in the machine's own namespace: every address is one this module gave to a
namespace it created, each namespace has only ``lo`` and ``eth0`` with the subnet's route (no
default route), so no packet can leave for the machine's real interfaces or any other address.
The bridge lives in a namespace of its own, away from the host's netfilter rules.
:meth:`HostNetwork.remove` deletes every namespace it created (the veth pairs go with them), also
after a failure half-way; :meth:`HostNetwork.link` takes a host's cable out and puts it back.

A process is run in a host's namespace by :func:`in_namespace`: ``ip netns exec NS`` execs the
command in place, so the child's pid is the node's and signals reach it.  Needs root (CI runs as
root) and iproute2; :func:`namespaces_available` says whether this machine allows it, and why not.
"""
from dataclasses import dataclass, field
import ipaddress
import os
import re
import shutil
import subprocess
import time

from snake_graph.errors import GraphError

#: a command to iproute2 may take this long [s]
IP_TIMEOUT = 20.0


def _ip(*arguments, check=True):
    try:
        done = subprocess.run(['ip', *arguments], capture_output=True, text=True,
                              timeout=IP_TIMEOUT)
    except (OSError, subprocess.TimeoutExpired) as error:
        raise GraphError(f'ip {" ".join(arguments)}: {error}') from None
    if check and done.returncode != 0:
        raise GraphError(f'ip {" ".join(arguments)}: {done.stderr.strip() or done.returncode}')
    return done


def namespaces_available():
    """
    Return ``(True, '')`` if this process can create network namespaces, else ``(False, why)``.

    It tries: root, ``ip`` on the PATH, and one namespace made and removed.
    """
    if os.geteuid() != 0:
        return False, 'network namespaces need root (CI runs as root)'
    if shutil.which('ip') is None:
        return False, 'iproute2 (ip) is not installed'
    probe = f'snprobe{os.getpid() % 100000}'
    made = _ip('netns', 'add', probe, check=False)
    if made.returncode != 0:
        return False, f'ip netns add failed: {made.stderr.strip()}'
    _ip('netns', 'del', probe, check=False)
    return True, ''


def remove_stale(prefix='sn'):
    """
    Delete the namespaces of earlier runs that were killed before they could (SIGKILL).

    Those named ``<prefix><7 digits>...`` (:class:`HostNetwork`'s of ``snake graph --netns``)
    that no process is in and whose run's pid (the digits) is not alive.  Returns their names.
    """
    listed = _ip('netns', 'list', check=False).stdout.split('\n')
    removed = []
    for line in listed:
        match = re.fullmatch(rf'({re.escape(prefix)}(\d{{7}})\w*)(?: \(id: \d+\))?',
                             line.strip())
        if match is None:
            continue
        name, pid = match.group(1), int(match.group(2))
        if _ip('netns', 'pids', name, check=False).stdout.strip() or os.path.exists(
                f'/proc/{pid}'):
            continue
        if _ip('netns', 'del', name, check=False).returncode == 0:
            removed.append(name)
    return removed


def in_namespace(namespace, argv):
    """Return ``argv`` run in network namespace ``namespace`` (ip netns exec, in place)."""
    return ['ip', 'netns', 'exec', namespace, *argv]


@dataclass
class HostNetwork:
    """
    Hosts on a private LAN of namespaces (module docstring).

    ``hosts``: host name -> its IPv4 address, all in one private ``/prefix_length`` network;
    ``prefix``: the namespaces' name prefix (unique per run, at most 9 letters or digits, so that
    interface names stay under the kernel's 15); ``mtu`` of every link.
    """

    hosts: dict
    prefix: str
    prefix_length: int = 24
    mtu: int = 1500
    created: list = field(default_factory=list)

    def __post_init__(self):
        if not self.prefix.isalnum() or len(self.prefix) > 9:
            raise GraphError(f'prefix: at most 9 letters or digits, got {self.prefix!r}')
        self.hosts = dict(self.hosts)
        networks = {ipaddress.ip_interface(f'{address}/{self.prefix_length}').network
                    for address in self.hosts.values()}
        if len(networks) != 1 or not next(iter(networks)).is_private:
            raise GraphError(f'hosts: the addresses must lie in one private '
                             f'/{self.prefix_length} network to be made here, got {self.hosts}')
        self._names = list(self.hosts)

    @property
    def bridge(self):
        """Return the bridge's namespace."""
        return f'{self.prefix}br'

    def namespace(self, host):
        """Return the namespace of ``host``."""
        return f'{self.prefix}{self._names.index(host) + 1}'

    def address(self, host):
        """Return the address of ``host`` on the LAN."""
        return self.hosts[host]

    def create(self, timeout=5.0):
        """
        Make the namespaces, the bridge and the links; on a failure remove what was made.

        Returns when every host's link is up (within ``timeout`` [s]): Fast DDS computes a
        process's host id once, from the interfaces that are up, so a node started before its
        link would take its host for another's and use shared memory across hosts.
        """
        try:
            self._add(self.bridge)
            _ip('-n', self.bridge, 'link', 'add', 'br0', 'type', 'bridge')
            _ip('-n', self.bridge, 'link', 'set', 'br0', 'mtu', str(self.mtu), 'up')
            for index, host in enumerate(self.hosts, 1):
                namespace = self.namespace(host)
                self._add(namespace)
                _ip('-n', self.bridge, 'link', 'add', f'v{index}', 'mtu', str(self.mtu), 'type',
                    'veth', 'peer', 'name', 'eth0', 'netns', namespace)
                _ip('-n', self.bridge, 'link', 'set', f'v{index}', 'master', 'br0', 'up')
                _ip('-n', namespace, 'addr', 'add', f'{self.address(host)}/{self.prefix_length}',
                    'dev', 'eth0')
                _ip('-n', namespace, 'link', 'set', 'eth0', 'mtu', str(self.mtu), 'up')
            deadline = time.monotonic() + timeout
            while not all(self.carrier(host) for host in self.hosts):
                if time.monotonic() > deadline:
                    down = [host for host in self.hosts if not self.carrier(host)]
                    raise GraphError(f'the links of {", ".join(down)} are not up after '
                                     f'{timeout} s')
                time.sleep(0.05)        # polling the kernel's link state, bounded above
        except BaseException:           # Ctrl-C too: no half-made LAN is left behind
            self.remove()
            raise
        return self

    def _add(self, namespace):
        self.created.append(namespace)          # before: a timed-out add may have made it
        _ip('netns', 'add', namespace)
        # IPv4 only: no IPv6 link-local address, so no solicitations to ff02:: either
        _ip('netns', 'exec', namespace, 'sysctl', '-q', '-w',
            'net.ipv6.conf.all.disable_ipv6=1', 'net.ipv6.conf.default.disable_ipv6=1')
        _ip('-n', namespace, 'link', 'set', 'lo', 'up')

    def carrier(self, host):
        """Return whether the eth0 of ``host`` is up and has a link: LOWER_UP."""
        done = _ip('-n', self.namespace(host), '-br', 'link', 'show', 'eth0', check=False)
        return done.returncode == 0 and 'LOWER_UP' in done.stdout

    def link(self, host, up):
        """Take ``host``'s cable out (``up=False``) or put it back, at the bridge's end."""
        _ip('-n', self.bridge, 'link', 'set', f'v{self._names.index(host) + 1}',
            'up' if up else 'down')

    def remove(self):
        """Delete every namespace this network made (the links go with them); return errors."""
        errors = []
        for namespace in reversed(self.created):
            done = _ip('netns', 'del', namespace, check=False)
            if done.returncode != 0:
                errors.append(f'{namespace}: {done.stderr.strip()}')
        self.created.clear()
        return errors

    def __enter__(self):
        return self.create()

    def __exit__(self, *exc):
        self.remove()

"""
What the hosts profile sends, and where (docs/hosts.md, "The Fast DDS profile for hosts").

A bounded burst of images (640x480 bgr8 at 60 Hz) from a publisher in one network namespace to a
subscriber in another, with ``config/fastdds_profile_hosts.xml`` and
``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` (bench/bench_hosts.py's datagram count).  Checked:
nothing leaves by the machine's own interfaces (their transmit counters in the root namespace do
not move) while the namespaces' links carry the images; every socket of the probes is bound to
the any-address, loopback or the namespace's own LAN address, and talks (TCP) only to the LAN;
the datagrams per image are printed.  Needs root and iproute2, as test_hosts.py.
"""
import importlib.util
import os
import subprocess

from .test_hosts import leftover_namespaces, remove_namespaces, require_namespaces

IMAGES = 120                   # 2 s at 60 Hz
HOSTS = {'a': '10.77.8.1', 'b': '10.77.8.2'}


def _bench(repo_root):
    spec = importlib.util.spec_from_file_location(
        'bench_hosts', os.path.join(repo_root, 'bench', 'bench_hosts.py'))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def interface_packets(namespace=None):
    """Interface name -> (received, transmitted) packets, from /proc/net/dev (root: None)."""
    command = ['cat', '/proc/net/dev']
    if namespace is not None:
        command = ['ip', 'netns', 'exec', namespace] + command
    text = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    packets = {}
    for line in text.splitlines()[2:]:
        name, numbers = line.split(':', 1)
        fields = numbers.split()
        packets[name.strip()] = (int(fields[1]), int(fields[9]))
    return packets


def sockets(namespace):
    """(protocol, local address, peer address) of every UDP and TCP socket in ``namespace``."""
    text = subprocess.run(['ip', 'netns', 'exec', namespace, 'ss', '-Hantu'],
                          capture_output=True, text=True, check=True).stdout
    found = []
    for line in text.splitlines():
        fields = line.split()
        found.append((fields[0], fields[4].rsplit(':', 1)[0], fields[5].rsplit(':', 1)[0]))
    return found


def test_the_hosts_profile_sends_only_on_loopback_and_the_test_lan(repo_root):
    require_namespaces()
    bench = _bench(repo_root)
    prefix = f'snd{os.getpid() % 10**5}'
    seen = {}

    def inspect(places):
        for role, namespace in places.items():
            seen[role] = (namespace, sockets(namespace), interface_packets(namespace))

    root_before = interface_packets()
    try:
        counted = bench.datagrams_per_image(
            os.path.join(repo_root, 'config', 'fastdds_profile_hosts.xml'), IMAGES,
            int(os.environ['ROS_DOMAIN_ID']), HOSTS, inspect=inspect)
        assert leftover_namespaces(prefix, hosts=2) == []
    finally:
        remove_namespaces(prefix)
    root_after = interface_packets()
    assert counted['received'] == IMAGES
    # the machine's own interfaces (not loopback) sent nothing more during the run
    own = [name for name in root_before if name != 'lo' and name in root_after]
    assert {name: root_after[name][1] - root_before[name][1] for name in own} == \
        dict.fromkeys(own, 0)
    # ... while the publisher's link carried the images: an image is 15 datagrams of 64 KB,
    # each about 45 IP fragments at MTU 1500
    namespace, bound, links = seen['pub']
    assert set(links) == {'lo', 'eth0'}
    assert links['eth0'][1] >= IMAGES * counted['fragments'] * 40, links
    for role, (namespace, bound, _) in seen.items():
        address = HOSTS['a' if role == 'pub' else 'b']
        local = {'0.0.0.0', '127.0.0.1', address}
        for protocol, mine, peer in bound:
            assert mine in local, (role, protocol, mine, peer)
            assert peer in {'0.0.0.0', '*', '127.0.0.1', *HOSTS.values()}, (role, protocol, peer)
    pub = counted['pub']
    print(f'hosts profile: {pub["OutDatagrams"] / IMAGES:.2f} datagrams out per image for '
          f'{counted["fragments"]} fragments, receive-buffer drops '
          f'{counted["sub"]["RcvbufErrors"]}')

"""
Tests of snake_graph.shm_cleanup: stale Fast DDS shared-memory files go, live ones stay.

Unit tests use fake segments and lock files in a temporary directory, locked by a child process
(an ``flock`` is per open file, so a lock of this process would not test another owner).  The
real test starts ROS node processes, which put their segments in /dev/shm (Fast DDS has no easy
way to put them elsewhere): it only asserts about the files of the processes it started, and runs
the same safe cleanup as the graph does, which leaves what any live process holds, including the
files of other tests running on this machine.
"""
import os
import signal
import subprocess
import sys
from test.support import sigint_default
import time

import pytest
from snake_graph import shm_cleanup
from snake_graph.shm_cleanup import clean_stale_segments, DEFAULT_MIN_AGE, lock_is_held

# A child that holds an flock on each of argv[2:] (mode argv[1]: 'ex' or 'sh') until its stdin
# closes; 'locked' on stdout says the locks are taken.
LOCK_HOLDER = """
import fcntl, sys
mode = fcntl.LOCK_EX if sys.argv[1] == 'ex' else fcntl.LOCK_SH
files = [open(path, 'rb') for path in sys.argv[2:]]
for f in files:
    fcntl.flock(f, mode | fcntl.LOCK_NB)
print('locked', flush=True)
sys.stdin.read()
"""

# A ROS node with a publisher and a subscription, alive until killed (bounded to 120 s).
ROS_NODE = """
import time
import rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node('shm_cleanup_probe')
publisher = node.create_publisher(String, 'shm_cleanup_probe', 10)
node.create_subscription(String, 'shm_cleanup_probe', lambda message: None, 10)
end = time.monotonic() + 120.0
while time.monotonic() < end:
    publisher.publish(String(data='x'))
    rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.05)
"""

OLD = time.time() - 3600.0


def wait_until(predicate, timeout, what):
    """Wait until ``predicate()`` is true; fail after ``timeout`` seconds."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            pytest.fail(f'timed out after {timeout} s waiting for {what}')
        time.sleep(0.02)


def make_files(directory, names, mtime=OLD, size=0):
    """Create ``names`` in ``directory`` (``size`` bytes each, modified at ``mtime``)."""
    for name in names:
        path = os.path.join(directory, name)
        with open(path, 'wb') as f:
            f.write(b'\0' * size)
        os.utime(path, (mtime, mtime))


def existing(directory):
    return set(os.listdir(directory))


class LockHolder:
    """A child process that holds flocks on files until it is closed."""

    def __init__(self, paths, mode='ex'):
        self.process = subprocess.Popen([sys.executable, '-c', LOCK_HOLDER, mode, *paths],
                                        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        line = self.process.stdout.readline()
        assert line == 'locked\n', f'lock holder failed: {line!r}'

    def close(self):
        self.process.stdin.close()
        self.process.wait(timeout=10)


@pytest.fixture
def holders():
    started = []
    yield lambda paths, mode='ex': started.append(LockHolder(paths, mode)) or started[-1]
    for holder in started:
        holder.close()


SEGMENT = 'fastrtps_0123456789abcdef'
PORT = 'fastrtps_port7415'
OTHER_SEGMENT = 'fastdds_fedcba9876543210'


def test_stale_segment_and_port_are_removed(tmp_path):
    make_files(tmp_path, [SEGMENT, SEGMENT + '_el'], size=1000)
    make_files(tmp_path, [PORT, PORT + '_el', f'sem.{PORT}_mutex'], size=100)
    report = clean_stale_segments(tmp_path)
    assert existing(tmp_path) == set()
    assert report.removed_segments == 2
    assert report.removed_files == 5
    assert report.removed_bytes == 2000 + 300
    assert report.kept_segments == 0
    assert sorted(report.removed_names) == [SEGMENT + '_el', PORT + '_el']
    assert 'removed 2 stale segments (5 files' in report.log_line()


def test_segment_locked_by_live_process_is_kept(tmp_path, holders):
    live, dead = SEGMENT, 'fastdds_fedcba9876543210'
    make_files(tmp_path, [live, live + '_el', dead, dead + '_el'], size=10)
    holders([str(tmp_path / (live + '_el'))])
    report = clean_stale_segments(tmp_path)
    assert existing(tmp_path) == {live, live + '_el'}
    assert report.kept_names == [live + '_el']
    assert report.kept_bytes == 20
    assert report.removed_names == [dead + '_el']
    assert lock_is_held(tmp_path / (live + '_el'))
    assert not lock_is_held(tmp_path / 'fastrtps_0123456789abcdef')


def test_port_shared_lock_held_is_kept_and_released_one_is_removed(tmp_path, holders):
    shared = 'fastrtps_port7413'
    make_files(tmp_path, [shared, shared + '_sl', f'sem.{shared}_mutex'])
    make_files(tmp_path, [PORT, PORT + '_sl', f'sem.{PORT}_mutex'])
    holder = holders([str(tmp_path / (shared + '_sl'))], mode='sh')
    report = clean_stale_segments(tmp_path)
    assert existing(tmp_path) == {shared, shared + '_sl', f'sem.{shared}_mutex'}
    assert report.kept_names == [shared + '_sl']
    # Once its holder has exited, the port is stale.
    holder.close()
    report = clean_stale_segments(tmp_path)
    assert existing(tmp_path) == set()
    assert report.removed_names == [shared + '_sl']


def test_stale_lock_with_a_held_sibling_lock_keeps_the_segment(tmp_path, holders):
    make_files(tmp_path, [PORT, PORT + '_el', PORT + '_sl', f'sem.{PORT}_mutex'])
    holders([str(tmp_path / (PORT + '_sl'))], mode='sh')
    report = clean_stale_segments(tmp_path)
    assert existing(tmp_path) == {PORT, PORT + '_el', PORT + '_sl', f'sem.{PORT}_mutex'}
    assert report.removed_segments == 0
    assert sorted(report.kept_names) == [PORT + '_el', PORT + '_sl']


def test_unrecognised_files_are_left(tmp_path):
    others = [
        'fastrtps_port7000',                    # port segment without a lock file
        'sem.fastrtps_port7000_mutex',
        'fastrtps_0123456789abcdef',            # segment without a lock file
        'fast_datasharing_01.0f.aa.bb.cc.dd.ee.ff.00.11.22.33_0.0.1.3',
        'fastrtps_0123456789ABCDEF_el',         # not how Fast DDS names them
        'fastrtps_0123_el',
        'fastrtps_0123456789abcdef_el.bak',
        'lttng-ust-wait-6',
        'someone_else_el',
    ]
    make_files(tmp_path, others)
    report = clean_stale_segments(tmp_path)
    assert existing(tmp_path) == set(others)
    assert report.removed_segments == report.kept_segments == 0
    assert report.unrecognised_files == len(others)


def test_young_unlocked_lock_is_kept_until_min_age(tmp_path):
    now = time.time()
    make_files(tmp_path, [SEGMENT, SEGMENT + '_el'], mtime=now - 1.0)
    report = clean_stale_segments(tmp_path, min_age=5.0, now=now)
    assert existing(tmp_path) == {SEGMENT, SEGMENT + '_el'}
    assert report.kept_segments == 1
    report = clean_stale_segments(tmp_path, min_age=5.0, now=now + 5.0)
    assert existing(tmp_path) == set()
    assert report.removed_segments == 1


def test_young_lock_file_is_not_locked_by_the_cleaner(tmp_path, monkeypatch):
    # Fast DDS opens a lock file, then takes a non-blocking flock: a cleaner holding the lock
    # on a young file in between would make its creator fail, so young files are not locked.
    now = time.time()
    make_files(tmp_path, [SEGMENT, SEGMENT + '_el', PORT + '_sl'], mtime=now - 1.0)
    make_files(tmp_path, [OTHER_SEGMENT, OTHER_SEGMENT + '_el'])   # old: locked and judged
    locked = []
    real_flock = shm_cleanup.fcntl.flock

    def recording_flock(fd, operation):
        locked.append(os.path.basename(os.readlink(f'/proc/self/fd/{fd}')))
        return real_flock(fd, operation)

    monkeypatch.setattr(shm_cleanup.fcntl, 'flock', recording_flock)
    report = clean_stale_segments(tmp_path, min_age=5.0, now=now)
    assert locked == [OTHER_SEGMENT + '_el']
    assert sorted(report.kept_names) == sorted([SEGMENT + '_el', PORT + '_sl'])
    assert report.removed_names == [OTHER_SEGMENT + '_el']


def test_dry_run_removes_nothing(tmp_path):
    make_files(tmp_path, [SEGMENT, SEGMENT + '_el'], size=7)
    report = clean_stale_segments(tmp_path, dry_run=True)
    assert existing(tmp_path) == {SEGMENT, SEGMENT + '_el'}
    assert report.removed_segments == 1 and report.removed_bytes == 14
    assert report.log_line().startswith(f'shared memory {tmp_path}: would remove 1 stale')


def test_symlinked_lock_file_is_not_followed(tmp_path):
    target = tmp_path / 'elsewhere'
    target.mkdir()
    make_files(target, ['victim'])
    shm = tmp_path / 'shm'
    shm.mkdir()
    make_files(shm, [SEGMENT])
    os.symlink(target / 'victim', shm / (SEGMENT + '_el'))
    report = clean_stale_segments(shm)
    assert existing(shm) == {SEGMENT, SEGMENT + '_el'}
    assert existing(target) == {'victim'}
    assert report.kept_segments == 1
    assert report.errors and report.errors[0].startswith(SEGMENT + '_el')


def test_missing_directory_gives_empty_report(tmp_path):
    report = clean_stale_segments(tmp_path / 'absent')
    assert report.removed_segments == report.kept_segments == report.unrecognised_files == 0


@pytest.mark.parametrize('kwargs, message', [
    ({'directory': 3}, 'directory must be a path, got 3'),
    ({'min_age': -1.0}, 'min_age must be a number of seconds >= 0, got -1.0'),
    ({'min_age': 'soon'}, "min_age must be a number of seconds >= 0, got 'soon'"),
])
def test_bad_arguments_are_named(tmp_path, kwargs, message):
    kwargs.setdefault('directory', tmp_path)
    with pytest.raises((TypeError, ValueError), match=message):
        clean_stale_segments(**kwargs)


# --- real ROS processes in /dev/shm -------------------------------------------------------------

SHM = '/dev/shm'


def held_lock_files(pid):
    """Return the names of the Fast DDS lock files in /dev/shm that process ``pid`` has open."""
    names = set()
    fd_dir = f'/proc/{pid}/fd'
    for fd in os.listdir(fd_dir):
        try:
            target = os.readlink(os.path.join(fd_dir, fd))
        except OSError:
            continue  # closed meanwhile
        directory, name = os.path.split(target)
        if directory == SHM and name.startswith(('fastrtps_', 'fastdds_')) and \
                name.endswith(('_el', '_sl')):
            names.add(name)
    return names


def age(name):
    """Return the seconds since ``name`` in /dev/shm was modified; infinite if it is gone."""
    try:
        return time.time() - os.stat(os.path.join(SHM, name)).st_mtime
    except FileNotFoundError:
        return float('inf')


def is_segment_lock(name):
    """Return whether ``name`` is a writer segment's lock (random name, never reused)."""
    return '_port' not in name


def start_node(env):
    return subprocess.Popen([sys.executable, '-c', ROS_NODE], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            preexec_fn=sigint_default)


def wait_for_segments(process, timeout=60.0):
    """Wait until ``process`` holds a segment lock and a port lock; return its lock files."""
    def ready():
        if process.poll() is not None:
            pytest.fail(f'ROS node exited with {process.returncode}: {process.stderr.read()}')
        names = held_lock_files(process.pid)
        return any(map(is_segment_lock, names)) and not all(map(is_segment_lock, names))
    wait_until(ready, timeout, f'the shared-memory segments of process {process.pid}')
    return held_lock_files(process.pid)


@pytest.mark.skipif(not os.path.isdir(SHM), reason='no /dev/shm')
def test_killed_node_segments_are_removed_and_live_node_segments_kept(ros_env):
    # The two nodes in different domains, so that neither maps the other's segments (Fast DDS in
    # the survivor would otherwise remove the dead one's segments itself, before the cleanup).
    domain = int(ros_env['ROS_DOMAIN_ID'])
    other_env = dict(ros_env, ROS_DOMAIN_ID=str(domain % 101 + 1))
    victim, survivor = start_node(ros_env), start_node(other_env)
    try:
        victim_locks = wait_for_segments(victim)
        survivor_locks = wait_for_segments(survivor)
        victim_segments = {name[:-3] for name in victim_locks if is_segment_lock(name)}
        assert victim_segments <= existing(SHM)

        report = clean_stale_segments()
        assert victim_locks | survivor_locks <= set(report.kept_names)
        assert victim_locks | survivor_locks | victim_segments <= existing(SHM)

        victim.send_signal(signal.SIGKILL)
        victim.wait(timeout=30)
        segment_locks = {name for name in victim_locks if is_segment_lock(name)}
        port_locks = victim_locks - segment_locks
        # Its segments (random names) stay behind until they are cleaned.  Its ports have names
        # other processes of the machine use too (Fast DDS may take over or remove a dead one's
        # port lock at any time), so they are only asserted about below.
        assert segment_locks | victim_segments <= existing(SHM)
        # The cleanup leaves a lock file younger than DEFAULT_MIN_AGE: wait until they are older.
        wait_until(lambda: all(age(name) > DEFAULT_MIN_AGE + 0.1 for name in victim_locks),
                   DEFAULT_MIN_AGE + 30.0, 'the lock files to be older than DEFAULT_MIN_AGE')

        before = existing(SHM)
        report = clean_stale_segments()
        left = existing(SHM)
        # Its segments are gone, removed by this cleanup (unless a concurrent cleaner, another
        # test run's, removed them first); its port locks are gone unless a live process has
        # taken the same port meanwhile.
        assert not (victim_segments | segment_locks) & left
        assert segment_locks & before <= set(report.removed_names)
        for name in port_locks:
            assert name not in left or lock_is_held(os.path.join(SHM, name)), name
        # The live node's files are all there, still held by it.
        assert survivor.poll() is None
        assert survivor_locks <= left
        assert survivor_locks <= held_lock_files(survivor.pid)
        assert survivor_locks <= set(report.kept_names)
        assert all(lock_is_held(os.path.join(SHM, name)) for name in survivor_locks)
    finally:
        # SIGINT lets the survivor remove its own files; SIGKILL is for a node that hangs.
        for process in (victim, survivor):
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait(timeout=30)
            process.stderr.close()

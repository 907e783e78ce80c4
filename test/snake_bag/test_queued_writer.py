"""The queued writer: everything queued is written, backlogs beyond the bound are counted."""
import os
from test.snake_bag.support import add_topic, joint_state_cdr
from test.support import wait_for
import threading

from snake_bag.bag_writer import BagWriter
from snake_bag.queued_writer import QueuedBagWriter
from snake_bag.reader import BagReader
from snake_bag.writer_options import WriterOptions


def test_queued_writer_writes_everything_without_a_wake_up_per_message(tmp_path):
    folder = str(tmp_path / 'queued')
    writer = BagWriter(folder, WriterOptions(compression='lz4', chunk_size=4096,
                                             max_chunk_duration=0.05))
    add_topic(writer, '/js', 'sensor_msgs/msg/JointState')
    queued = QueuedBagWriter(writer, write_period=0.01, wake_bytes=1 << 30)
    messages = [joint_state_cdr(index, index) for index in range(300)]
    for index, data in enumerate(messages):
        assert queued.write('/js', data, 1000 + index, 900 + index, index + 1)
    # written by the thread's periodic pass, chunks closed by max_chunk_duration: on disk
    # before close, as the crash-safety promise needs
    assert wait_for(lambda: writer.topics['/js'].message_count == len(messages), timeout=20)
    assert wait_for(lambda: os.path.getsize(writer.file_paths[0]) > sum(map(len, messages)) // 4,
                    timeout=20)
    assert queued.close() is None
    with BagReader(folder) as bag:
        assert [m.data for m in bag.messages()] == messages


def test_queued_writer_counts_what_exceeds_the_backlog_bound(tmp_path):
    writer = BagWriter(str(tmp_path / 'bounded'), WriterOptions(compression='none'))
    add_topic(writer, '/js', 'sensor_msgs/msg/JointState')
    release = threading.Event()
    original = writer.write

    def slow_write(*args):
        release.wait(20)
        original(*args)
    writer.write = slow_write
    data = joint_state_cdr(0, 0)
    queued = QueuedBagWriter(writer, max_queue_bytes=len(data) * 5, write_period=0.01)
    accepted = [queued.write('/js', data, index, index, index + 1) for index in range(20)]
    release.set()
    assert queued.close() is None
    refused = accepted.count(False)
    assert refused >= 20 - 6  # at most the bound (plus the one being written) was accepted
    assert queued.dropped_queue_full['/js'] == refused
    assert writer.topics['/js'].message_count == 20 - refused

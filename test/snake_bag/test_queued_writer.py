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


# Tests added for mutation testing (mutation/equivalent.md lists the survivors left).

class _RecordingWriter:
    """Stands in for a BagWriter: records calls; ``fail_with`` makes write() raise it."""

    def __init__(self, fail_with=None):
        self.calls = []
        self.fail_with = fail_with

    def add_topic(self, *args, **kwargs):
        self.calls.append(('topic', args))

    def write(self, *args):
        if self.fail_with is not None:
            raise self.fail_with
        self.calls.append(('msg', args))

    def poll(self):
        pass

    def close(self):
        self.calls.append(('close', ()))


def test_a_failed_write_is_reported_once_and_later_writes_are_refused():
    from snake_bag.errors import BagWriteError
    writer = _RecordingWriter(fail_with=BagWriteError('writing x failed: the disk is full'))
    queued = QueuedBagWriter(writer, write_period=0.005)
    reported = []
    queued.on_error = reported.append
    assert queued.write('/js', b'abc', 1, 2) is True
    wait_for(lambda: queued.error is not None, 5, what='the writer thread to fail')
    assert queued.error == 'writing x failed: the disk is full'
    assert queued.write('/js', b'abc', 3, 4) is False
    assert queued.close() == 'writing x failed: the disk is full'
    assert reported == ['writing x failed: the disk is full']


def test_the_queue_takes_exactly_max_queue_bytes_and_passes_sequence_0_by_default():
    writer = _RecordingWriter()
    queued = QueuedBagWriter(writer, max_queue_bytes=6, write_period=60.0, wake_bytes=1 << 30)
    assert queued.write('/js', b'abc', 1, 2) is True
    assert queued.write('/js', b'def', 3, 4) is True         # 6 bytes = the bound: still taken
    assert queued.write('/js', b'g', 5, 6) is False
    assert queued.dropped_queue_full == {'/js': 1}
    assert queued.close() is None
    assert writer.calls == [('msg', ('/js', b'abc', 1, 2, 0)), ('msg', ('/js', b'def', 3, 4, 0)),
                            ('close', ())]


def test_a_backlog_of_exactly_wake_bytes_wakes_the_writer_thread():
    writer = _RecordingWriter()
    queued = QueuedBagWriter(writer, write_period=3600.0, wake_bytes=6)
    queued.write('/js', b'abc', 1, 2)                  # 3 bytes: the thread sleeps on
    queued.write('/js', b'def', 3, 4)                  # 6 bytes = wake_bytes: wakes it
    wait_for(lambda: len(writer.calls) == 2, 5, what='the woken thread to write both')
    assert queued.close() is None


class _FullRecordingWriter(_RecordingWriter):
    """Also records add_topic's keywords; ``poll_error`` / ``close_error`` are raised there."""

    def __init__(self, fail_with=None, poll_error=None, close_error=None):
        super().__init__(fail_with)
        self.poll_error, self.close_error = poll_error, close_error

    def add_topic(self, *args, **kwargs):
        self.calls.append(('topic', args, kwargs))

    def poll(self):
        if self.poll_error is not None:
            raise self.poll_error

    def close(self):
        if self.close_error is not None:
            raise self.close_error
        super().close()


def test_topics_pass_through_whole_and_written_bytes_leave_the_backlog():
    writer = _FullRecordingWriter()
    queued = QueuedBagWriter(writer, write_period=0.005)
    queued.add_topic('/js', 'sensor_msgs/msg/JointState', serialization_format='cdr')
    queued.write('/js', b'abcd', 1, 2, 7)
    wait_for(lambda: len(writer.calls) == 2, 5, what='the topic and the message')
    assert writer.calls == [('topic', ('/js', 'sensor_msgs/msg/JointState'),
                             {'serialization_format': 'cdr'}),
                            ('msg', ('/js', b'abcd', 1, 2, 7))]
    assert queued.queued_bytes == 0
    assert queued.close() is None


def test_unexpected_poll_and_close_errors_stop_the_recording_with_their_message():
    from snake_bag.errors import BagWriteError
    crashing = _FullRecordingWriter(fail_with=ValueError('bad index'))
    queued = QueuedBagWriter(crashing, write_period=0.005)
    queued.write('/js', b'x', 1, 2)
    assert queued.close() == 'bag writer failed: ValueError: bad index'
    polling = _FullRecordingWriter(poll_error=BagWriteError('chunk flush failed'))
    queued = QueuedBagWriter(polling, write_period=0.005)
    wait_for(lambda: queued.error is not None, 5, what='the poll to fail')
    assert queued.close() == 'chunk flush failed'
    closing = _FullRecordingWriter(close_error=BagWriteError('summary write failed'))
    assert QueuedBagWriter(closing, write_period=0.005).close() == 'summary write failed'


def test_messages_queued_behind_a_failed_write_are_dropped_at_once():
    # 100 messages queued while the thread sleeps; the first write fails; close() must drop
    # the other 99 in one pass and end the thread, not one per wake-up (an hour apart here)
    from snake_bag.errors import BagWriteError
    writer = _RecordingWriter(fail_with=BagWriteError('writing x failed: the disk is full'))
    queued = QueuedBagWriter(writer, write_period=3600.0, wake_bytes=1 << 30)
    for index in range(100):
        assert queued.write('/js', b'abc', index, index) is True
    assert queued.close(timeout=10.0) == 'writing x failed: the disk is full'
    assert not queued._thread.is_alive()
    assert writer.calls == [('close', ())]


def test_close_gives_up_on_a_writer_that_hangs_and_says_so():
    release = threading.Event()

    class HangingWriter(_RecordingWriter):
        def write(self, *args):
            release.wait(20.0)        # a disk that stopped answering (bounded for the test)

    writer = HangingWriter()
    queued = QueuedBagWriter(writer, write_period=0.005)
    assert queued.write('/js', b'abc', 1, 2) is True
    try:
        expected = 'the bag writer did not finish the queue within 0.2 s'
        assert queued.close(timeout=0.2) == expected
        assert queued._thread.is_alive()
    finally:
        release.set()
    assert wait_for(lambda: not queued._thread.is_alive(), 10, what='the thread to end')

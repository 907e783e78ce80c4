"""Our MCAP file writer writes what mcap.writer.Writer writes, byte for byte (the bag format
must not change), and the bag writer keeps its crash-safety behaviour."""
import io

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer as McapWriter

from snake_bag.mcap_file_writer import McapFileWriter

_MCAP_COMPRESSION = {'lz4': CompressionType.LZ4, 'zstd': CompressionType.ZSTD,
                     'none': CompressionType.NONE}


class _TellingBuffer(io.BytesIO):
    """A stream like the bag's file: write, tell and (optionally) writev."""

    def writev(self, pieces):
        return sum(self.write(piece) for piece in pieces)


def _operations(seed, chunk_size):
    """A random mix of small and chunk-sized messages on three channels, explicit chunk
    closes (the writer's max_chunk_duration) and metadata records."""
    rng = np.random.default_rng(seed)
    operations = []
    t = 1_700_000_000_000_000_000
    for _ in range(300):
        draw = rng.random()
        t += int(rng.integers(-2_000, 1_000_000))  # log times not always increasing
        if draw < 0.05:
            operations.append(('flush',))
        elif draw < 0.07:
            operations.append(('metadata', f'm{len(operations)}', {'k': str(draw)}))
        else:
            size = int(rng.integers(0, 300)) if draw < 0.9 else int(
                rng.integers(chunk_size // 2, chunk_size * 2))
            data = rng.integers(0, 8, size, dtype=np.uint8).tobytes()  # compressible
            operations.append(('message', int(rng.integers(1, 4)), t, data,
                               t - int(rng.integers(0, 10**6)), int(rng.integers(0, 2**32))))
    return operations


def _replay(writer, operations, flush, register):
    writer.start(profile='ros2', library='test library')
    schema = writer.register_schema('pkg/msg/A', 'ros2msg', b'int32 a\n')
    schema_b = writer.register_schema('pkg/msg/B', 'ros2msg', b'float64 b\n' * 50)
    for index, schema_id in enumerate((schema, schema_b, schema_b)):
        register(f'/topic_{index}', 'cdr', schema_id, {'offered_qos_profiles': '[]',
                                                       'topic_type_hash': f'RIHS01_{index}'})
    for operation in operations:
        if operation[0] == 'flush':
            flush()
        elif operation[0] == 'metadata':
            writer.add_metadata(operation[1], operation[2])
        else:
            _, channel, log_time, data, publish_time, sequence = operation
            writer.add_message(channel, log_time, data, publish_time, sequence)
    writer.add_metadata('rosbag2', {'serialized_metadata': 'version: 9'})
    writer.finish()


@pytest.mark.parametrize('compression', ['lz4', 'zstd', 'none'])
@pytest.mark.parametrize('crcs', [False, True])
@pytest.mark.parametrize('writev', [False, True])
def test_file_is_byte_identical_to_the_mcap_library_writer(compression, crcs, writev):
    chunk_size = 4096
    operations = _operations(seed=len(compression) + 2 * crcs, chunk_size=chunk_size)
    theirs = io.BytesIO()
    reference = McapWriter(theirs, chunk_size=chunk_size,
                           compression=_MCAP_COMPRESSION[compression], enable_crcs=crcs)
    _replay(reference, operations, reference.flush,
            lambda topic, encoding, schema_id, metadata: reference.register_channel(
                topic, encoding, schema_id, metadata))
    ours_stream = _TellingBuffer() if writev else io.BytesIO()
    ours = McapFileWriter(ours_stream, chunk_size, compression, enable_crcs=crcs)
    _replay(ours, operations, ours.finish_chunk, ours.register_channel)
    assert ours_stream.getvalue() == theirs.getvalue()
    # and it is a file with several chunks and every message (not two identical empty files)
    reader = make_reader(io.BytesIO(ours_stream.getvalue()))
    summary = reader.get_summary()
    sent = [o for o in operations if o[0] == 'message']
    assert summary.statistics.message_count == len(sent)
    assert summary.statistics.chunk_count > 10
    got = sorted((m.log_time, m.data) for _, _, m in reader.iter_messages(log_time_order=False))
    assert got == sorted((o[2], o[3]) for o in sent)


def test_message_data_may_be_any_bytes_like_object():
    stream = _TellingBuffer()
    writer = McapFileWriter(stream, 1024, 'lz4')
    writer.start('ros2', 'x')
    channel = writer.register_channel('/a', 'cdr', writer.register_schema('A', 'ros2msg', b''),
                                      {})
    payloads = [bytes(range(200)), bytearray(b'\x01' * 3000), memoryview(b'abc' * 700)[5:900]]
    for index, payload in enumerate(payloads):
        writer.add_message(channel, index, payload, index, index)
    writer.finish()
    reader = make_reader(io.BytesIO(stream.getvalue()))
    assert [m.data for _, _, m in reader.iter_messages()] == [bytes(p) for p in payloads]

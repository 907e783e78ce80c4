"""A bad storage option is refused with a message naming the option and the value."""
import pytest
from snake_bag.writer_options import WriterOptions


@pytest.mark.parametrize('options, message', [
    ({'compression': 'gzip'}, "compression 'gzip'"),
    ({'chunk_size': 100}, 'chunk_size 100'),
    ({'max_bag_size': 10}, 'max_bag_size 10'),
    ({'max_bag_size': -1}, 'max_bag_size -1'),
    ({'max_bag_duration': -2.0}, 'max_bag_duration -2.0'),
    ({'max_chunk_duration': 0.0}, 'max_chunk_duration 0.0'),
])
def test_bad_options_name_option_and_value(options, message):
    with pytest.raises(ValueError, match=message):
        WriterOptions(**options).validate()


def test_no_split_and_the_smallest_split_are_valid():
    assert WriterOptions(max_bag_size=0).validate().max_bag_size == 0
    assert WriterOptions(max_bag_size=1024, chunk_size=1024).validate().chunk_size == 1024

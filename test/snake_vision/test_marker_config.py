"""The marker layout YAML: defaults, errors that name the field, brightness-mode layouts."""
from test.snake_vision.support import MARKERS

import pytest
from snake_vision.errors import MarkerConfigError
from snake_vision.marker_config import layout_from_dict, load_marker_layout
import yaml


def _markers(**changes):
    data = yaml.safe_load(open(MARKERS))['markers']
    data.update(changes)
    return data


def test_marker_layout_defaults():
    layout = load_marker_layout(MARKERS)
    assert layout.names == ('front', 'rear')
    assert layout.distances.tolist() == [0.016, 0.052]
    assert layout.height == 0.03


def test_marker_layout_errors_name_the_field():
    items = _markers()['items']
    with pytest.raises(MarkerConfigError, match='distance_along_link'):
        layout_from_dict(_markers(items=[{'name': 'a'}, items[1]]))
    with pytest.raises(MarkerConfigError, match='overlap'):
        layout_from_dict(_markers(items=[dict(items[0], distance_along_link=0.05), items[1]]))
    with pytest.raises(MarkerConfigError, match='hsv_low'):
        layout_from_dict(_markers(items=[dict(items[0], hsv_low=[200, 0, 0]), items[1]]))
    with pytest.raises(MarkerConfigError, match='at least two'):
        layout_from_dict(_markers(items=items[:1]))


def test_brightness_mode_needs_an_asymmetric_layout():
    def item(name, s):
        return {'name': name, 'distance_along_link': s}
    with pytest.raises(MarkerConfigError, match='non-symmetric'):
        layout_from_dict(_markers(detection='brightness', diameter=0.012,
                                  items=[item('a', 0.01), item('b', 0.05)]))
    with pytest.raises(MarkerConfigError, match='non-symmetric'):
        layout_from_dict(_markers(detection='brightness', diameter=0.012,
                                  items=[item('a', 0.01), item('b', 0.03), item('c', 0.05)]))
    layout = layout_from_dict(_markers(
        detection='brightness', diameter=0.012,
        items=[item('a', 0.008), item('b', 0.026), item('c', 0.058)]))
    assert layout.detection == 'brightness'

"""The topic contract: every topic's type is installed and its QoS is a valid profile; unknown
type names give an error that names them."""
import pytest

from msg_schemas.contract import TOPICS, message_class
from msg_schemas.errors import MsgSchemaError, UnknownMessageTypeError
from msg_schemas.qos import profile_to_dict


@pytest.mark.parametrize('key', sorted(TOPICS))
def test_every_contract_topic_has_an_installed_type_and_its_qos(key):
    spec = TOPICS[key]
    assert spec.key == key and spec.name.startswith('/')
    cls = spec.message_class()
    assert f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}' == spec.type_name
    form = profile_to_dict(spec.qos_profile())
    assert (form['history'], form['depth'], form['reliability'], form['durability']) == (
        'keep_last', spec.depth, spec.reliability, spec.durability)


def test_contract_names_are_unique():
    names = [spec.name for spec in TOPICS.values()]
    assert len(names) == len(set(names))


@pytest.mark.parametrize('type_name', ['std_msgs/msg/NoSuchType', 'no_such_msgs/msg/Thing',
                                       'std_msgs/String', ''])
def test_an_unknown_type_name_is_named_in_the_error(type_name):
    with pytest.raises(UnknownMessageTypeError, match=repr(type_name)) as caught:
        message_class(type_name)
    assert isinstance(caught.value, LookupError) and isinstance(caught.value, MsgSchemaError)

"""Every error of snake_graph derives from GraphError; bad input is also a ValueError."""
import inspect

import pytest
from snake_graph import dds_profile, errors, experiment_cli, graph, report


@pytest.mark.parametrize('module', [dds_profile, experiment_cli, graph, report])
def test_the_graph_modules_define_no_error_of_their_own(module):
    own = [name for name, value in vars(module).items()
           if inspect.isclass(value) and issubclass(value, BaseException)
           and value.__module__ == module.__name__]
    assert own == []


def test_a_bad_profile_is_a_graph_error_and_a_value_error(tmp_path):
    with pytest.raises(errors.ProfileError, match='missing.xml') as raised:
        dds_profile.write_profile_with_participant_id(tmp_path / 'missing.xml', 41,
                                                      tmp_path / 'out.xml')
    assert isinstance(raised.value, errors.GraphError)
    assert isinstance(raised.value, ValueError)

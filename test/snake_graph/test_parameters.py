"""Each node's params file in the run folder = its params file in config/ + the run's overrides."""
from pathlib import Path
import shutil

from snake_common.config import config_dir
import snake_graph.graph as graph_module
from snake_graph.graph import ExperimentGraph, IMAGE_TOPICS_REGEX
from snake_sim.experiment import load_experiment
import yaml


def written(graph, name):
    with open(graph.write_params_file(name), encoding='utf-8') as stream:
        return yaml.safe_load(stream)['/**']['ros__parameters']


def file_values(folder, *parts):
    with open(Path(folder).joinpath(*parts), encoding='utf-8') as stream:
        return yaml.safe_load(stream)['/**']['ros__parameters']


def test_written_params_are_the_config_files_plus_the_overrides(tmp_path):
    graph = ExperimentGraph(load_experiment('case2'), tmp_path / 'run', record=True,
                            record_images=False, domain_id=1)
    overrides = graph.overrides()
    driver_file = file_values(config_dir(), 'driver', 'driver_params.yaml')
    driver = written(graph, 'driver')
    assert driver == {**driver_file, **overrides['driver']}
    assert driver['port'] == graph.port_link and driver['latency_timer_ms'] == 4.0
    assert driver['command_timeout'] == driver_file['command_timeout']      # from the file
    recorder = written(graph, 'recorder')
    assert recorder == {**file_values(config_dir(), 'recorder.yaml'), **overrides['recorder']}
    assert recorder['exclude_regex'] == IMAGE_TOPICS_REGEX
    assert recorder['output'] == str(tmp_path / 'run' / 'bag')
    assert written(graph, 'controller')['alpha'] == 0.005           # the experiment's section


def test_a_change_in_a_config_file_shows_up_in_the_run(tmp_path, monkeypatch):
    copy = tmp_path / 'config'
    shutil.copytree(config_dir(), copy)
    driver = copy / 'driver' / 'driver_params.yaml'
    driver.write_text(driver.read_text().replace('command_timeout: 0.1', 'command_timeout: 0.25'))
    recorder = copy / 'recorder.yaml'
    recorder.write_text(recorder.read_text().replace('compression: none', 'compression: zstd')
                        .replace('exclude_regex: ""', 'exclude_regex: /rosout'))
    monkeypatch.setattr(graph_module, 'config_path', lambda *parts: str(copy.joinpath(*parts)))
    graph = ExperimentGraph(load_experiment('case2'), tmp_path / 'run', record=True,
                            record_images=True, domain_id=1)
    assert written(graph, 'driver')['command_timeout'] == 0.25
    assert written(graph, 'recorder')['compression'] == 'zstd'
    assert written(graph, 'recorder')['exclude_regex'] == '/rosout'       # images recorded
    without_images = ExperimentGraph(load_experiment('case2'), tmp_path / 'run2', record=True,
                                     record_images=False, domain_id=1)
    assert written(without_images, 'recorder')['exclude_regex'] == \
        f'(?:/rosout)|(?:{IMAGE_TOPICS_REGEX})'

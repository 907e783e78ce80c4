"""
What a run's report needs of one robot, read from the run's bags instead of the observer.

``snake experiment`` records every topic; its observer then drops the high-rate topics once the
loop is closed (each reader costs CPU in the publisher and the reader: docs/budget.md), and the
report reads them here, from the bag folders the recorder wrote (``bag`` and, after respawns,
``bag_1``, ``bag_2``, ...).  The rows are the observer's
(:func:`snake_graph.graph.observation_rows`), with the recorder's reception time (the MCAP log
time) as the time a message was received.
"""
from msg_schemas.contract import TOPICS
from snake_bag.errors import BagError
from snake_bag.reader import BagReader, decode_cdr, describe_error
from snake_graph.errors import GraphError
from snake_graph.graph import observation_rows, SERIES_TOPICS

#: what :func:`recorded_series` returns in ``series``
SERIES = ('true_pose', 'measured_pose', 'joint_states', 'commands')


def recorded_series(bag_folders, namespaces=('/',), until=None):
    """
    Return namespace -> ``{'series', 'counts', 'first_received'}`` of each robot, in one pass.

    As :func:`snake_graph.experiment_cli.collect` gives them from an observer: ``series`` name ->
    rows (:data:`SERIES`), ``counts`` topic key -> messages, ``first_received`` topic key -> the
    first one's reception [s, wall clock].  Messages received after ``until`` [s, wall clock] are
    left out.  A bag that cannot be read (a recorder killed before it closed its bag: ``snake bag
    recover`` mends it) raises :class:`~snake_graph.errors.GraphError` naming it.
    """
    names = {TOPICS[key].resolved_name(namespace): (namespace, key)
             for namespace in namespaces for key in SERIES_TOPICS}
    recorded = {namespace: {'series': {name: [] for name in SERIES},
                            'counts': dict.fromkeys(SERIES_TOPICS, 0), 'first_received': {}}
                for namespace in namespaces}
    end_ns = None if until is None else int(until * 1e9)
    for folder in bag_folders:
        try:
            with BagReader(folder) as reader:
                topics = [name for name in names if name in reader.topics]
                if not topics:
                    continue
                for message in reader.messages(topics, end_ns=end_ns):
                    namespace, key = names[message.topic]
                    robot = recorded[namespace]
                    received = message.log_time_ns * 1e-9
                    robot['counts'][key] += 1
                    robot['first_received'].setdefault(key, received)
                    decoded = decode_cdr(message.type_name, message.data)
                    for name, row in observation_rows(key, decoded, received):
                        if name in robot['series']:
                            robot['series'][name].append(row)
        except BagError as error:
            raise GraphError(f'the bag {folder} cannot be read: {describe_error(error)} '
                             '(snake bag recover may mend it)') from None
    return recorded

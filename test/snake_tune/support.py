"""
Recorded runs for the snake_tune tests: bags written from the offline continuous-time simulation.

The run is paper case 2 on the experiment's robot, integrated by RK4 (snake_control.simulation,
independent of the closed loop under test) and written as the graph records it: the parameters
document and the robot standing still from bag time 0 until the activation at ``ACTIVATED_AT``,
then head pose, true head pose, joint states (positions and velocities), commands and the
controller's metrics (``t`` since activation) every 10 ms.
"""
from test.snake_bag.support import add_topic, pose_cdr, stamp, STORE, T0

from msg_schemas.contract import TOPICS
import numpy as np
from snake_bag.bag_writer import BagWriter
from snake_bag.writer_options import WriterOptions
from snake_control.controller_params import parameters_document
from snake_control.cost import manipulabilities
from snake_control.simulation import simulate
from snake_sim.experiment import load_experiment

ACTIVATED_AT = 0.5
PERIOD = 0.01


def ns_at(seconds):
    return T0 + int(round(seconds * 1e9))


def write_recorded_run(folder, seconds=6.0, changes=None, with_parameters=True,
                       with_true_pose=True, without=(), later_changes=None, step=0.001,
                       pose_latency=0.0, joint_latency=0.0):
    """
    Write the bag; return ``(params, result)``: the parameters used and the SimulationResult.

    ``changes``: parameters changed on the experiment's controller; ``without``: contract keys of
    topics left out; ``later_changes``: ``(bag time, changes)`` of a second parameters message
    (recorded only: the simulated run does not change); ``step`` [s] of the integration;
    ``pose_latency`` and ``joint_latency`` [s]: from a head pose's or a joint state's stamp to
    when the recorder got it (its log time).
    """
    experiment = load_experiment('case2')
    params = experiment.controller.with_changes(dict(changes or {}))
    robot = params.robot_model
    result = simulate(robot, experiment.initial_q, params.desired_trajectory, params.gains,
                      seconds, step, PERIOD)
    types = STORE.types
    writer = BagWriter(folder, WriterOptions(compression='zstd'))
    topics = {key: TOPICS[key] for key in ('head_pose', 'sim_true_head_pose', 'joint_states',
                                           'joint_velocity_command', 'controller_metrics',
                                           'controller_parameters')
              if key not in without and (with_true_pose or key != 'sim_true_head_pose')
              and (with_parameters or key != 'controller_parameters')}
    for key, spec in topics.items():
        add_topic(writer, spec.name, spec.type_name, spec.durability)
    if 'controller_parameters' in topics:
        text = parameters_document(params, T0 * 1e-9)
        writer.write(topics['controller_parameters'].name, bytes(STORE.serialize_cdr(
            types['std_msgs/msg/String'](data=text), 'std_msgs/msg/String')), ns_at(0.0),
            ns_at(0.0))
        if later_changes is not None:
            time, values = later_changes
            text = parameters_document(params.with_changes(values), T0 * 1e-9 + time)
            writer.write(topics['controller_parameters'].name, bytes(STORE.serialize_cdr(
                types['std_msgs/msg/String'](data=text), 'std_msgs/msg/String')), ns_at(time),
                ns_at(time))
    still = np.arange(0.0, ACTIVATED_AT - 1e-9, PERIOD)
    rows = [(t, result.q[0], np.zeros(robot.input_dim), None) for t in still]
    rows += [(ACTIVATED_AT + t, q, u, t) for t, q, u in zip(result.times, result.q, result.u)]
    theta_rate = np.gradient(np.array([q[3:] for _, q, _, _ in rows]),
                             np.array([t for t, _, _, _ in rows]), axis=0)
    for (t, q, u, since), rate in zip(rows, theta_rate):
        ns = ns_at(t)
        for key, latency in (('head_pose', pose_latency), ('sim_true_head_pose', 0.0)):
            if key in topics:
                writer.write(topics[key].name, pose_cdr(ns, q[0], q[1], q[2]),
                             ns + 1 + int(round(latency * 1e9)), ns)
        if 'joint_states' in topics:
            joints = types['sensor_msgs/msg/JointState'](
                header=types['std_msgs/msg/Header'](stamp=stamp(ns), frame_id=''),
                name=list(params.joint_names), position=np.asarray(q[3:], dtype=float),
                velocity=np.asarray(rate, dtype=float), effort=np.array([], dtype=float))
            writer.write(topics['joint_states'].name, bytes(STORE.serialize_cdr(
                joints, 'sensor_msgs/msg/JointState')), ns + 2 + int(round(joint_latency * 1e9)),
                ns)
        if since is None:
            continue
        if 'joint_velocity_command' in topics:
            command = types['sensor_msgs/msg/JointState'](
                header=types['std_msgs/msg/Header'](stamp=stamp(ns), frame_id=''),
                name=list(params.active_joint_names), position=np.array([], dtype=float),
                velocity=np.asarray(u, dtype=float), effort=np.array([], dtype=float))
            writer.write(topics['joint_velocity_command'].name, bytes(STORE.serialize_cdr(
                command, 'sensor_msgs/msg/JointState')), ns + 3, ns + 3)
        if 'controller_metrics' in topics:
            measures = manipulabilities(robot, q)
            values = [measures.manipulability_a, measures.manipulability_b, 0.0, 0.0, since,
                      t, 0.0]
            labels = 'manipulability_a,manipulability_b,V,null_space_share,t,' \
                     'head_pose_stamp,head_pose_age'
            message = types['std_msgs/msg/Float64MultiArray'](
                layout=types['std_msgs/msg/MultiArrayLayout'](
                    dim=[types['std_msgs/msg/MultiArrayDimension'](label=labels, size=7,
                                                                   stride=7)],
                    data_offset=0),
                data=np.asarray(values, dtype=float))
            writer.write(topics['controller_metrics'].name, bytes(STORE.serialize_cdr(
                message, 'std_msgs/msg/Float64MultiArray')), ns + 4, ns + 4)
    writer.close()
    return params, result

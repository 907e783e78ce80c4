# snake graph config/graph/hosts_sim.yaml --netns: sim.yaml's graph over three hosts, as a lab
# runs it (docs/hosts.md): the cameras' computer runs the vision node, the robot's computer the
# driver and the controller (and here the simulated robot, whose rendered cameras then send their
# images to the camera host over the network), a workstation the recorder.  On real machines,
# each runs `snake graph <this file> --host <its name> --domain-id N` (the same N everywhere);
# --netns runs every host here in a network namespace of its own (root).
namespace: /
run_dir: runs/hosts_graph
hosts:
  camera: {address: 10.77.0.1}
  robot: {address: 10.77.0.2}
  workstation: {address: 10.77.0.3}
nodes:
  sim:
    host: robot
    parameters:
      experiment: case2
      port_link: '{run_dir}/motor_bus'
  driver:
    host: robot
    params: ../driver/driver_params.yaml
    parameters:
      port: '{run_dir}/motor_bus'
      latency_timer_ms: 4.0
  controller:
    host: robot
    params: ../controller.yaml
    parameters:
      autostart: true
  vision:
    host: camera
  recorder:
    host: workstation
    params: ../recorder.yaml

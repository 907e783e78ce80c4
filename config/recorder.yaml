# recorder_node parameters (ROS 2 params file; "/**" matches the node whatever its name or namespace):
#   recorder_node --ros-args --params-file config/recorder.yaml -p output:=runs/today
# Floating-point parameters must be written as floats (1.0, not 1).
/**:
  ros__parameters:
    output: ""                   # bag folder; "" = rosbag2_YYYY_MM_DD-HH_MM_SS in the cwd
    compression: none            # MCAP chunk compression: none, lz4 (cheap), zstd (smaller)
    chunk_size: 786432           # [bytes] MCAP chunk size (rosbag2's default, 768 KiB)
    max_bag_size: 0              # [bytes] split the bag at this file size; 0 = never
    max_bag_duration: 0.0        # [s] split the bag after this long; 0 = never
    max_chunk_duration: 1.0      # [s] close a chunk holding messages this old (crash safety)
    fsync_period: 1.0            # [s] fsync at most this often (power loss loses <= this)
    reserve_bytes: 262144        # [bytes] kept free for the summary + metadata.yaml on a full disk
    # topics: [/snake/joint_states, /snake/head_pose]   # default: every topic (like -a)
    regex: ""                    # also record topics fully matching this
    # exclude_topics: [/rosout]
    exclude_regex: ""            # never record topics fully matching this
    include_hidden_topics: false
    discovery_period: 0.1        # [s] graph polling for new topics
    drain_period: 0.01           # [s] recorded messages are taken from the middleware this often
    queue_depth: 1000            # subscription depth of topics whose rate is unknown
    min_queue_depth: 100
    queue_seconds: 1.0           # contract topics: depth = this many seconds of their rate
    max_queue_bytes: 536870912   # [bytes] writer backlog bound; beyond it: counted as dropped
    diagnostics_period: 1.0      # [s] statistics on /diagnostics
    frames: true                 # write /tf_static (cameras in world) and /tf (world -> head)
    cameras_config: cameras      # config/vision: the camera frame names
    extrinsics_config: extrinsics   # config/vision: the camera poses in world
    exit_on_write_error: false   # false: a full disk stops the recording, the node stays up

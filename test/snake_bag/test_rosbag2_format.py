"""metadata.yaml and QoS exactly in rosbag2's (Jazzy, version 9) form."""
from msg_schemas.qos import INFINITE_NSEC, INFINITE_SEC, qos_profile_dict
import pytest
from snake_bag import rosbag2_format as fmt

# metadata.yaml written by `ros2 bag record` on Jazzy (mcap storage), verbatim.
JAZZY_METADATA = """rosbag2_bagfile_information:
  version: 9
  storage_identifier: mcap
  duration:
    nanoseconds: 28000217976
  starting_time:
    nanoseconds_since_epoch: 1791340443504644767
  message_count: 29
  topics_with_message_count:
    - topic_metadata:
        name: /number_count
        type: example_interfaces/msg/Int64
        serialization_format: cdr
        offered_qos_profiles:
          - history: unknown
            depth: 0
            reliability: reliable
            durability: volatile
            deadline:
              sec: 9223372036
              nsec: 854775807
            lifespan:
              sec: 9223372036
              nsec: 854775807
            liveliness: automatic
            liveliness_lease_duration:
              sec: 9223372036
              nsec: 854775807
            avoid_ros_namespace_conventions: false
        type_description_hash: RIHS01_1b3b9a6502f560d079520c73c685a9550e5a1838d2cefd537fe0aba75a3639a0
      message_count: 29
  compression_format: ""
  compression_mode: ""
  relative_file_paths:
    - rosbag2_2026_10_07-10_34_02_0.mcap
  files:
    - path: rosbag2_2026_10_07-10_34_02_0.mcap
      starting_time:
        nanoseconds_since_epoch: 1791340443504644767
      duration:
        nanoseconds: 28000217976
      message_count: 29
  custom_data: ~
  ros_distro: jazzy"""  # noqa: E501 (rosbag2's own type_description_hash line)


def test_metadata_yaml_matches_what_rosbag2_jazzy_writes():
    start, duration, name = 1791340443504644767, 28000217976, 'rosbag2_2026_10_07-10_34_02_0.mcap'
    qos = [qos_profile_dict(history='unknown', depth=0)]
    topic = fmt.topic_information(
        '/number_count', 'example_interfaces/msg/Int64', qos,
        'RIHS01_1b3b9a6502f560d079520c73c685a9550e5a1838d2cefd537fe0aba75a3639a0', 29)
    metadata = fmt.bag_metadata(start, duration, 29, [topic],
                                [fmt.file_information(name, start, duration, 29)],
                                ros_distro='jazzy')
    assert fmt.metadata_yaml_text(metadata) == JAZZY_METADATA


def test_channel_qos_metadata_is_a_yaml_dump_of_the_list():
    profiles = [qos_profile_dict(durability='transient_local', depth=1,
                                 lifespan_ns=10_000_000_000)]
    text = fmt.channel_qos_metadata(profiles)
    assert text.startswith('- history: keep_last\n  depth: 1\n  reliability: reliable\n'
                           '  durability: transient_local\n')
    assert '  lifespan:\n    sec: 10\n    nsec: 0\n' in text
    assert fmt.channel_qos_metadata([]) == '[]'
    assert fmt.parse_qos_profiles(text) == profiles


def test_version_8_integer_qos_is_understood():
    v8 = ('- history: 3\n  depth: 0\n  reliability: 2\n  durability: 1\n  deadline:\n'
          '    sec: 2147483647\n    nsec: 4294967295\n  lifespan:\n    sec: 0\n    nsec: 0\n'
          '  liveliness: 1\n  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n'
          '  avoid_ros_namespace_conventions: false')
    (profile,) = fmt.parse_qos_profiles(v8)
    assert (profile['history'], profile['reliability'], profile['durability']) == (
        'unknown', 'best_effort', 'transient_local')
    assert profile['deadline'] == {'sec': INFINITE_SEC, 'nsec': INFINITE_NSEC}
    with pytest.raises(fmt.MetadataError, match='reliability'):
        fmt.parse_qos_profiles([dict(profile, reliability='sometimes')])


def test_request_and_offer_adaptation_follow_rosbag2():
    reliable_latched = qos_profile_dict(durability='transient_local')
    best_effort = qos_profile_dict(reliability='best_effort')
    assert fmt.adapt_request_to_offers([reliable_latched]) == ('reliable', 'transient_local')
    assert fmt.adapt_request_to_offers([reliable_latched, best_effort]) == ('best_effort',
                                                                            'volatile')
    assert fmt.adapt_offer_to_recorded_offers([reliable_latched])['durability'] == \
        'transient_local'
    assert fmt.adapt_offer_to_recorded_offers([reliable_latched, best_effort]) == \
        qos_profile_dict()

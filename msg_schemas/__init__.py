"""
The topic contract (names, types, QoS, rates) and the MCAP/ros2msg schema texts.

Every node, the recorder and the tests read topic names and QoS from :mod:`msg_schemas.contract`;
nothing else spells a topic name.
"""

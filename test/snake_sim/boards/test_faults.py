"""
Fault injection (snake_sim.boards.faults).

Corrupted packets are never executed, drops are counted, bad rates are refused naming the field.
"""
import random
from test.snake_sim.boards.support import PH
from test.support import wait_for

import dynamixel_sdk as sdk
import pytest
from snake_driver import control_table as ct
from snake_driver import protocol as proto
from snake_sim.boards.errors import EmulatorError
from snake_sim.boards.faults import FaultConfig, FaultInjector


def new_stats():
    return {'dropped_in': 0, 'corrupted_in': 0, 'crc_errors': 0, 'dropped_out': 0,
            'corrupted_out': 0, 'statuses_sent': 0}


def test_corrupted_instruction_packets_are_never_executed(port, emulator, table):
    group = sdk.GroupSyncWrite(port, PH, ct.GOAL_VELOCITY.address, 4)
    for joint in table.active:
        group.addParam(joint.motor_id, [7, 0, 0, 0])
    emulator.set_faults(corrupt_rate=1.0)
    for _ in range(30):
        group.txPacket()
    ping = PH.ping(port, 1)
    assert ping[1] != sdk.COMM_SUCCESS
    wait_for(lambda: emulator.stats['corrupted_in'] >= 31, 5, what='packets processed')
    assert emulator.stats['crc_errors'] >= 31
    assert list(emulator.goal_log) == []
    emulator.set_faults(corrupt_rate=0.0)
    group.txPacket()
    wait_for(lambda: len(emulator.goal_log) == len(table.active), 5, what='the clean sync write')
    assert {value for _, _, value in emulator.goal_log} == {7}


def test_drops_lose_packets_in_both_directions_and_are_counted():
    stats = new_stats()
    injector = FaultInjector(FaultConfig(drop_rate=1.0), random.Random(0), stats)
    (packet,) = proto.PacketParser().feed(proto.encode_packet(1, proto.INST_PING))
    assert injector.receive(packet) is None
    assert injector.transmit([proto.encode_status(1), proto.encode_status(2)]) == b''
    assert (stats['dropped_in'], stats['dropped_out'], stats['statuses_sent']) == (1, 2, 0)
    injector.faults = FaultConfig()
    assert injector.receive(packet) is packet
    assert injector.transmit([proto.encode_status(1)]) == proto.encode_status(1)
    assert stats['statuses_sent'] == 1


def test_corrupted_status_packets_fail_their_crc():
    stats = new_stats()
    injector = FaultInjector(FaultConfig(corrupt_rate=1.0), random.Random(0), stats)
    sent = injector.transmit([proto.encode_status(3, 0, b'\x01\x02')])
    parser = proto.PacketParser()
    assert parser.feed(sent) == [] and parser.crc_errors == 1
    assert stats['corrupted_out'] == 1


@pytest.mark.parametrize('config, fragment', [
    (FaultConfig(drop_rate=1.5), 'drop_rate must be a probability in 0..1, got 1.5'),
    (FaultConfig(corrupt_rate=-0.1), 'corrupt_rate must be a probability in 0..1, got -0.1'),
    (FaultConfig(latency_s=2.0), 'latency_s must be in 0..1 s, got 2.0'),
])
def test_bad_fault_settings_name_the_field_and_value(config, fragment):
    with pytest.raises(EmulatorError, match=fragment.replace('.', r'\.')):
        config.validate()


# Tests added for mutation testing (mutation/equivalent.md lists the survivors left).

def test_each_drop_and_corruption_is_counted():
    stats = new_stats()
    injector = FaultInjector(FaultConfig(drop_rate=1.0), random.Random(0), stats)
    (packet,) = proto.PacketParser().feed(proto.encode_packet(1, proto.INST_PING))
    injector.receive(packet)
    injector.receive(packet)
    assert stats['dropped_in'] == 2
    injector.faults = FaultConfig(corrupt_rate=1.0)
    injector.transmit([proto.encode_status(1), proto.encode_status(2)])
    assert stats['corrupted_out'] == 2 and stats['statuses_sent'] == 2


def test_a_corrupted_status_differs_in_exactly_one_bit_of_its_crc():
    status = proto.encode_status(3, 0, b'\x01\x02\x03')
    for seed in range(40):
        injector = FaultInjector(FaultConfig(corrupt_rate=1.0), random.Random(seed), new_stats())
        sent = injector.transmit([status])
        changed = [i - len(status) for i, (a, b) in enumerate(zip(sent, status)) if a != b]
        assert len(sent) == len(status) and len(changed) == 1 and changed[0] in (-1, -2), seed
        assert bin(sent[changed[0]] ^ status[changed[0]]).count('1') == 1, seed


@pytest.mark.parametrize('latency_s', [1.0, 1.5])
def test_a_latency_of_a_second_or_more_is_refused(latency_s):
    with pytest.raises(EmulatorError, match=rf'latency_s must be in 0\.\.1 s, got {latency_s}'):
        FaultConfig(latency_s=latency_s).validate()
    assert FaultConfig(latency_s=0.999).validate().latency_s == 0.999


def test_every_corrupted_instruction_packet_is_rejected_and_counted_once():
    # Parameters of 0x01, 0x02, .., 0x80: a corruption that wrote a bit instead of flipping it
    # would leave some of these bytes unchanged and let the packet through.
    params = bytes([ct.GOAL_VELOCITY.address, 0]) + bytes(1 << bit for bit in range(8)) * 4
    (packet,) = proto.PacketParser().feed(proto.encode_packet(1, proto.INST_WRITE, params))
    stats = new_stats()
    injector = FaultInjector(FaultConfig(corrupt_rate=1.0), random.Random(0), stats)
    for _ in range(300):
        assert injector.receive(packet) is None
    assert (stats['corrupted_in'], stats['crc_errors'], stats['dropped_in']) == (300, 300, 0)

"""
Fault injection on the emulated bus: lost, corrupted and late packets, in both directions.

Rates are probabilities per packet and per direction, drawn from the emulator's seeded generator
(a run with the same seed and traffic injects the same faults).
"""
from dataclasses import dataclass
import time

from snake_driver import protocol as proto
from snake_sim.boards.errors import EmulatorError


@dataclass
class FaultConfig:
    """
    Fault injection, each rate a probability per packet and per direction.

    ``drop_rate``: an instruction packet is lost before the device sees it, or a status packet is
    not sent.  ``corrupt_rate``: a byte of a received packet is flipped before the CRC check (which
    then rejects it), or the CRC of a sent status packet is flipped.  ``latency_s``: delay before
    each response [s].
    """

    drop_rate: float = 0.0
    corrupt_rate: float = 0.0
    latency_s: float = 0.0

    def validate(self):
        """Raise :class:`EmulatorError` naming the bad field and its value; return ``self``."""
        for name in ('drop_rate', 'corrupt_rate'):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise EmulatorError(f'{name} must be a probability in 0..1, got {value!r}')
        if not 0.0 <= self.latency_s < 1.0:
            raise EmulatorError(f'latency_s must be in 0..1 s, got {self.latency_s!r}')
        return self


class FaultInjector:
    """
    Applies a :class:`FaultConfig` to received instruction packets and outgoing status packets.

    Counts into ``stats`` (the emulator's dict): ``dropped_in``, ``corrupted_in``, ``crc_errors``,
    ``dropped_out``, ``corrupted_out``, ``statuses_sent``.  Not thread-safe: the emulator calls it
    under its lock.
    """

    def __init__(self, faults, rng, stats):
        self.faults = faults.validate()
        self.rng = rng
        self.stats = stats

    def receive(self, packet):
        """Return the packet the device sees (``None`` if lost or rejected by its CRC check)."""
        faults, rng = self.faults, self.rng
        if faults.drop_rate and rng.random() < faults.drop_rate:
            self.stats['dropped_in'] += 1
            return None
        if faults.corrupt_rate and rng.random() < faults.corrupt_rate:
            # Flip one bit of a byte after the header, ID and length (bytes 0-6: a flip there
            # changes the framing or the addressee, another fault), i.e. of the instruction, the
            # parameters or the CRC; then run the device's own CRC check on it: the packet must
            # be rejected, never executed.
            raw = bytearray(packet.raw)
            position = rng.randrange(7, len(raw))
            raw[position] ^= 1 << rng.randrange(8)
            checker = proto.PacketParser()
            survivors = checker.feed(bytes(raw))
            self.stats['corrupted_in'] += 1
            self.stats['crc_errors'] += checker.crc_errors
            if not survivors:
                return None
            return survivors[0]   # a 16-bit CRC cannot miss a single-bit error; kept honest
        return packet

    def transmit(self, statuses):
        """
        Return the bytes that go on the line for ``statuses``.

        Lost ones left out, corrupted ones with a flipped CRC bit.
        """
        faults, rng = self.faults, self.rng
        out = bytearray()
        for status in statuses:
            if faults.drop_rate and rng.random() < faults.drop_rate:
                self.stats['dropped_out'] += 1
                continue
            if faults.corrupt_rate and rng.random() < faults.corrupt_rate:
                status = bytearray(status)
                status[-1 - rng.randrange(2)] ^= 1 << rng.randrange(8)
                self.stats['corrupted_out'] += 1
            out.extend(status)
            self.stats['statuses_sent'] += 1
        return bytes(out)

    def delay(self):
        """Wait the response latency (called outside the emulator's lock)."""
        latency_s = self.faults.latency_s
        if latency_s:
            time.sleep(latency_s)

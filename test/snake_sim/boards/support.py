"""Helpers of the emulated-board tests: the SDK's packet handler and register decoding."""
import struct

import dynamixel_sdk as sdk

#: the host side of Protocol 2.0, as the driver uses it
PH = sdk.PacketHandler(2.0)


def signed32(value):
    """
    Return the signed value a 4-byte register holds.

    ``value`` is as the SDK returns it (unsigned).
    """
    return struct.unpack('<i', struct.pack('<I', value))[0]

"""DroneCAN output of the power system over python-can (see :mod:`bridges.can.node`)."""

from bridges.can.node import DroneCanNode, parse_bus

__all__ = ["DroneCanNode", "parse_bus"]

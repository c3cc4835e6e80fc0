"""PX4 SITL backend: PX4's simulator_mavlink interface (TCP 4560 + instance) in lockstep."""

from bridges.px4.backend import Px4Backend, Px4Config, Px4Stats

__all__ = ["Px4Backend", "Px4Config", "Px4Stats"]

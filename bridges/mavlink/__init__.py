"""MAVLink bridges: the codec (records <-> wire) and the ground-station / MAVSDK endpoint."""

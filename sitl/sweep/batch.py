"""Many vehicles in one compiled call: the batch path of physics-only sweeps.

``VehicleBatch(sims)`` stacks the kernel arrays of several :class:`~sitl.simulation.Simulation`
objects (any scenarios at one physics rate) and advances them all with
:func:`vehicle.kernel.step_batch`, which steps each exactly as ``Simulation.step`` would, bit for
bit. ``gather()`` copies the stacked state back into the simulations, so their ``summary()``,
``truth()`` and ``energies()`` read as usual. Motor commands are set per vehicle with
``set_actuators``. Nothing here runs an autopilot: a flown case (``sitl sweep``) uses one
Simulation per case; this path is for open-loop studies (hover trims, step responses) and
``bench/sweep.py`` measures its vehicle-steps per second per core.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sitl.simulation import Simulation
from vehicle.kernel import step_batch
from vehicle.layout import A_THROTTLE, N_ROTORS, P_ARMED


def _pad_table(soc: np.ndarray, volts: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """An OCV table lengthened to ``size`` points that interpolates exactly as the original.

    Extra points lie above the last SoC (1 + k, strictly increasing) at the last voltage: the
    kernel's bisection finds the same segment for any SoC <= the last one, and SoC above it gets the
    last voltage either way.
    """
    extra = size - soc.size
    if extra == 0:
        return soc, volts
    s = np.concatenate([soc, soc[-1] + np.arange(1, extra + 1, dtype=np.float64)])
    v = np.concatenate([volts, np.full(extra, volts[-1])])
    return s, v


class VehicleBatch:
    """Several simulations advanced together (see the module docstring)."""

    def __init__(self, sims: Sequence[Simulation]) -> None:
        if not sims:
            raise ValueError("a batch needs at least one simulation")
        rates = {s.physics_dt_us for s in sims}
        if len(rates) != 1:
            raise ValueError(f"a batch steps at one physics rate; got steps of {sorted(rates)} µs")
        coupled = [i for i, s in enumerate(sims) if s.external_battery is not None]
        if coupled:  # its FMU is coupled from Python between steps (Simulation.step), not in here
            raise ValueError(f"vehicles {coupled} have an imported battery FMU: they cannot step in a batch")
        times = {s.time_us for s in sims}
        if len(times) != 1:
            raise ValueError(f"a batch starts at one time; got {sorted(times)} µs")
        self.sims = list(sims)
        self.dt_us = rates.pop()
        self.time_us = times.pop()
        self.x = np.stack([s.x for s in sims])
        self.aux = np.stack([s.aux for s in sims])
        self.p = np.stack([s.p for s in sims])
        self.rot = np.stack([s.rot for s in sims])
        size = max(s.ocv_soc.size for s in sims)
        tables = [_pad_table(s.ocv_soc, s.ocv_v, size) for s in sims]
        self.ocv_soc = np.stack([t[0] for t in tables])
        self.ocv_v = np.stack([t[1] for t in tables])

    def __len__(self) -> int:
        return len(self.sims)

    def set_actuators(self, i: int, controls: Sequence[float], armed: bool) -> None:
        """Motor commands 0..1 (PX4 order) and arming of vehicle ``i``, as ``Simulation.set_actuators``."""
        sim = self.sims[i]
        sim.set_actuators(controls, armed)
        self.aux[i, A_THROTTLE : A_THROTTLE + N_ROTORS] = sim.aux[A_THROTTLE : A_THROTTLE + N_ROTORS]
        self.p[i, P_ARMED] = sim.p[P_ARMED]

    def step(self, n: int = 1) -> None:
        """Advance every vehicle ``n`` physics steps in one compiled call."""
        self.time_us = step_batch(
            self.x, self.aux, self.p, self.rot, self.ocv_soc, self.ocv_v, self.time_us, self.dt_us, n
        )

    def gather(self) -> list[Simulation]:
        """Copy the batch's state back into its simulations (and their clocks); returns them."""
        for i, sim in enumerate(self.sims):
            sim.x[:] = self.x[i]
            sim.aux[:] = self.aux[i]
            sim.p[:] = self.p[i]
            sim.time_us = self.time_us
        return self.sims

"""A small sensor-only controller as a pythonfmu slave: rate damping + altitude hold on the baro.

Inputs are HIL_SENSOR quantities (gyro [rad/s], pressure altitude [m]); outputs the four throttles
in PX4 quad-X order. Built into an FMU by the FMI tests and flown with ``[controller] fmu``.
"""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability

from bridges.fmi.slave_support import RealWithUnit, complete_model_description, pin_binary

# PX4 quad-X: 0 front-right CCW, 1 rear-left CCW, 2 front-left CW, 3 rear-right CW
ROLL = (1.0, -1.0, -1.0, 1.0)  # more thrust on the right: a negative roll moment
PITCH = (-1.0, 1.0, -1.0, 1.0)  # more thrust at the rear: a negative pitch moment
YAW = (-1.0, -1.0, 1.0, 1.0)  # more CW rotors: a negative yaw moment


class AltitudeHold(Fmi2Slave):
    """u_k = hover + kp (h* - h) - kd dh/dt + rate damping (mixer of PX4 quad-X)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        pin_binary(self.resources, type(self).__name__)  # see bridges/fmi/slave_support.py
        self.gyro_x = self.gyro_y = self.gyro_z = 0.0
        self.baro_alt = 0.0
        self.target_altitude = 3.0
        self.hover = 0.5
        self.kp = 0.06
        self.kd = 0.08
        self.k_rate = 0.05
        self.throttle_fr = self.throttle_rl = self.throttle_fl = self.throttle_rr = 0.0
        self._home = None
        self._alt = 0.0
        self._climb = 0.0
        for name, unit in (("gyro_x", "rad/s"), ("gyro_y", "rad/s"), ("gyro_z", "rad/s"), ("baro_alt", "m")):
            self.register_variable(RealWithUnit(name, unit, causality=Fmi2Causality.input))
        for name in ("throttle_fr", "throttle_rl", "throttle_fl", "throttle_rr"):
            self.register_variable(RealWithUnit(name, "1", causality=Fmi2Causality.output))
        for name, unit in (
            ("target_altitude", "m"),
            ("hover", "1"),
            ("kp", "1"),
            ("kd", "1"),
            ("k_rate", "1"),
        ):
            self.register_variable(
                RealWithUnit(name, unit, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
            )

    def to_xml(self, model_options=None):
        return complete_model_description(super().to_xml(model_options or {}), self.vars.values())

    def do_step(self, current_time, step_size):
        if self._home is None:
            self._home = self.baro_alt
            self._alt = 0.0
        alt = self.baro_alt - self._home
        a = step_size / (step_size + 0.1)  # first-order filters of the noisy baro (0.1 s, 0.2 s)
        b = step_size / (step_size + 0.2)
        previous = self._alt
        self._alt += a * (alt - self._alt)
        self._climb += b * ((self._alt - previous) / step_size - self._climb)
        base = self.hover + self.kp * (self.target_altitude - self._alt) - self.kd * self._climb
        u = [
            base + self.k_rate * (self.gyro_x * ROLL[k] + self.gyro_y * PITCH[k] + self.gyro_z * YAW[k])
            for k in range(4)
        ]
        self.throttle_fr, self.throttle_rl, self.throttle_fl, self.throttle_rr = (
            min(1.0, max(0.0, v)) for v in u
        )
        return True

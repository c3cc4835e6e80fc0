"""MAVSDK's failure injection flow end to end (the upstream example ``failure_injection.py``).

Both MAVSDK Pythons: ``mavsdk_grpc`` (the classic asyncio API; it spawns ``mavsdk_server``) and the
native ``mavsdk`` 4.x (libmavsdk through ctypes). The flow: SYS_FAILURE_EN 1 through
``param.set_param_int``, arm, take off, inject motor 1 off; the vehicle's autopilot then detects the
lost motor. Every step has a timeout; the links are on free, non-default ports.

What hung or failed before (issue 12), with the wire evidence in the README ("Failure injection"):
MAVSDK's ``Failure::inject`` waits, without a timeout, while its SYS_FAILURE_EN state is unknown
(``while (_enabled == EnabledState::Init) sleep(10 ms)``, failure_impl.cpp) and returns DISABLED
without sending anything when it read 0: it reads the parameter once, when the plugin is enabled,
and is never told of a later change (MavlinkParameterClient::process_param_value does not call the
parameter subscriptions). The classic API's mavsdk_server creates the plugin at the first call
(after the example set the parameter); with the native API the plugin is made after the set.
"""

from __future__ import annotations

import asyncio
import threading
import time

import pytest
from mavlink_util import free_tcp_port, free_udp_port, poll_until, until

from sitl.run_loop import ServedVehicle


async def _grpc_flow(udp_port: int, grpc_port: int) -> dict:
    import mavsdk_grpc
    from mavsdk_grpc.failure import FailureType, FailureUnit

    drone = mavsdk_grpc.System(port=grpc_port)
    await asyncio.wait_for(drone.connect(system_address=f"udpin://127.0.0.1:{udp_port}"), 60)
    await until(drone.core.connection_state(), lambda s: s.is_connected, 60)
    await until(drone.telemetry.health(), lambda h: h.is_global_position_ok and h.is_home_position_ok, 60)
    out: dict = {}
    await asyncio.wait_for(drone.param.set_param_int("SYS_FAILURE_EN", 1), 30)
    await asyncio.wait_for(drone.action.arm(), 30)
    await asyncio.wait_for(drone.action.set_takeoff_altitude(10.0), 30)
    await asyncio.wait_for(drone.action.takeoff(), 30)
    await until(drone.telemetry.position(), lambda p: p.relative_altitude_m > 8.0, 90)
    await asyncio.wait_for(drone.failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 1), 30)
    out["injected"] = True
    # the vehicle falls: MAVSDK sees it leave the altitude
    low = await until(drone.telemetry.position(), lambda p: p.relative_altitude_m < 5.0, 60)
    out["fell_to_m"] = low.relative_altitude_m
    return out


@pytest.mark.timeout(300)
def test_mavsdk_grpc_failure_injection_example_flow():
    pytest.importorskip("mavsdk_grpc")
    udp_port, grpc_port = free_udp_port(), free_tcp_port()
    with ServedVehicle([f"udpout://127.0.0.1:{udp_port}"], speedup=4) as v:
        out = asyncio.run(asyncio.wait_for(_grpc_flow(udp_port, grpc_port), 240))
        failed = list(v.sim.motor_failed)
    assert v.error is None
    assert out["injected"] and failed == [True, False, False, False]
    assert out["fell_to_m"] < 5.0
    assert v.autopilot.failsafe["motor_failure"]  # the failure detector saw motor 1 stop drawing current


def _bounded(fn, timeout: float, what: str):
    """Run a blocking MAVSDK call in a thread: a hang is a failure after ``timeout`` s, not a stuck test."""
    box: dict = {}

    def run() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:  # noqa: BLE001 (reported below)
            box["error"] = exc

    th = threading.Thread(target=run, daemon=True)
    th.start()
    th.join(timeout)
    if th.is_alive():
        raise AssertionError(f"{what} did not return within {timeout:g} s")
    if "error" in box:
        raise box["error"]
    return box.get("value")


@pytest.mark.timeout(300)
def test_mavsdk_native_failure_injection_flow():
    mavsdk = pytest.importorskip("mavsdk")
    if not hasattr(mavsdk, "Mavsdk"):
        pytest.skip("needs the native mavsdk >= 4")
    from mavsdk.plugins.action import Action
    from mavsdk.plugins.failure import Failure, FailureError, FailureResult, FailureType, FailureUnit
    from mavsdk.plugins.param import Param
    from mavsdk.plugins.telemetry import Telemetry

    port = free_udp_port()
    with ServedVehicle([f"udpout://127.0.0.1:{port}"], speedup=4) as v:
        sdk = mavsdk.Mavsdk(
            mavsdk.Configuration.create_with_component_type(mavsdk.ComponentType.GROUND_STATION)
        )
        try:
            assert sdk.add_any_connection(f"udpin://127.0.0.1:{port}") == mavsdk.ConnectionResult.SUCCESS
            system = sdk.first_autopilot(60.0)
            assert system is not None
            action, param, telemetry = Action(system), Param(system), Telemetry(system)
            poll_until(telemetry.health_all_ok, bool, 60, "health_all_ok")
            early = Failure(system)  # reads SYS_FAILURE_EN = 0 now, and keeps it
            poll_until(lambda: v.endpoint.stats.rx_messages, lambda n: n > 0, 10, "a message")
            time.sleep(0.5)
            _bounded(lambda: param.set_param_int("SYS_FAILURE_EN", 1), 30, "set_param_int")
            assert v.autopilot.params.get("SYS_FAILURE_EN") == 1
            with pytest.raises(FailureError) as refused:
                _bounded(lambda: early.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 1), 30, "inject")
            assert refused.value.result == FailureResult.DISABLED  # MAVSDK's own cached view
            assert v.sim.motor_failed == [False] * 4  # nothing was sent
            failure = Failure(system)  # made after the parameter is set: it reads 1
            _bounded(action.arm, 30, "arm")
            _bounded(action.takeoff, 30, "takeoff")
            poll_until(telemetry.position, lambda p: p.relative_altitude_m > 2.0, 90, "airborne")
            _bounded(lambda: failure.inject(FailureUnit.SYSTEM_MOTOR, FailureType.OFF, 1), 30, "inject")
            failed = list(v.sim.motor_failed)
        finally:
            sdk.destroy()  # plugins and all, before the garbage collector does it in any order
    assert v.error is None
    assert failed == [True, False, False, False]

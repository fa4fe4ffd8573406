"""MAVSDK 4.x (the native-library Python API) as a ground station connecting to our vehicle."""

import math
import time

import pytest

from sitl_iasmc.orchestra import free_udp_port
from tests.integration.peers import processes

pytestmark = pytest.mark.timeout(120)


def test_mavsdk_finds_the_autopilot_and_reads_attitude_and_flight_mode():
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.telemetry import FlightMode, Telemetry

    gcs, port = free_udp_port(), free_udp_port()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection(f"udpin://127.0.0.1:{gcs}")
    with processes() as spawn:
        spawn(
            "vehicle",
            "--realtime",
            "--duration",
            "0",
            "--offboard",
            f"udpout:127.0.0.1:{port}",
            "--gcs",
            f"udpout:127.0.0.1:{gcs}",
        )
        system = sdk.first_autopilot(20.0)
        assert system is not None and system.get_system_id() == 1 and 1 in system.component_ids()
        telemetry = Telemetry(system)
        deadline = time.time() + 10
        while time.time() < deadline and math.isnan(telemetry.attitude_euler().roll_deg):
            time.sleep(0.2)
        assert telemetry.flight_mode() == FlightMode.MANUAL and not telemetry.armed()
        spawn("controller", "--connect", f"udpin:127.0.0.1:{port}", "--gcs", "none")
        deadline = time.time() + 20
        while time.time() < deadline and telemetry.flight_mode() != FlightMode.OFFBOARD:
            time.sleep(0.2)
        assert telemetry.flight_mode() == FlightMode.OFFBOARD and telemetry.armed()
        time.sleep(2.0)
        e = telemetry.attitude_euler()
        assert all(math.isfinite(v) for v in (e.roll_deg, e.pitch_deg, e.yaw_deg))
        assert (
            abs(e.roll_deg) < 20 and abs(e.pitch_deg) < 20 and abs(e.yaw_deg) > 0.5
        )  # it flies the paper's trajectory
    sdk.destroy()

"""A MAVSDK 4.x ground station as its own process (its native library may abort when collected, and
must not take pytest with it). `python mavsdk_gcs.py PORT`: listens on udpin PORT, prints one line per
stage ("autopilot ...", "manual", "offboard ...") and exits 0, or prints "failed: WHY" and exits 1.
The test starts the controller when it reads "manual"."""

import json
import math
import sys
import time


def wait(done, seconds: float) -> bool:
    deadline = time.monotonic() + seconds
    while not done():
        if time.monotonic() > deadline:
            return False
        time.sleep(0.1)
    return True


def main(port: int) -> int:
    from mavsdk import ComponentType, Configuration, Mavsdk
    from mavsdk.plugins.telemetry import FlightMode, Telemetry

    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    try:
        sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = sdk.first_autopilot(30.0)
        if system is None:
            print("failed: no autopilot within 30 s", flush=True)
            return 1
        print(f"autopilot {json.dumps({'sysid': system.get_system_id(), 'comps': list(system.component_ids())})}")
        telemetry = Telemetry(system)
        # the flight mode comes with the next heartbeat (1 Hz); a vehicle waiting for its controller
        # streams no attitude yet (its clock starts with the flight)
        if not wait(lambda: telemetry.flight_mode() == FlightMode.MANUAL and not telemetry.armed(), 10):
            print(f"failed: not MANUAL and disarmed: {telemetry.flight_mode()}, armed {telemetry.armed()}")
            return 1
        print("manual", flush=True)
        if not wait(lambda: telemetry.flight_mode() == FlightMode.OFFBOARD and telemetry.armed(), 30):
            print(f"failed: not OFFBOARD and armed: {telemetry.flight_mode()}, armed {telemetry.armed()}")
            return 1
        time.sleep(2.0)  # fly a little of the paper's trajectory
        if not wait(lambda: not math.isnan(telemetry.attitude_euler().roll_deg), 10):
            print("failed: no attitude in flight")
            return 1
        e = telemetry.attitude_euler()
        print(f"offboard {json.dumps({'roll': e.roll_deg, 'pitch': e.pitch_deg, 'yaw': e.yaw_deg})}", flush=True)
        return 0
    finally:
        sdk.destroy()


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1])))

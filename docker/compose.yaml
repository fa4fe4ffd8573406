# The vehicle, the companion controller and the ground station, one container each, on one network,
# addressed by service name. From the repository root:
#   docker compose -f docker/compose.yaml up --build        # flies the scenario once (about 25 s)
#   docker compose -f docker/compose.yaml stop groundstation  # the gcs writes its report on SIGTERM
# Signed: add -f docker/compose.signed.yaml. An external autopilot instead of our vehicle:
#   docker compose -f docker/compose.yaml --profile external up controller-external
# Restart policies: the vehicle never restarts (a restarted vehicle would fly the scenario again into
# the same tlog); the controllers and the ground station restart only on a crash (non-zero exit): after
# SIM COMPLETE the controller exits 0, and `docker compose stop` never triggers a restart.

x-sitl: &sitl
  image: sitl-iasmc:latest
  build: {context: .., dockerfile: docker/Dockerfile}
  networks: [sitl]

services:
  groundstation:
    <<: *sitl
    command: [gcs, --listen, "udpin:0.0.0.0:14550", --headless, --report, /data/report]
    volumes: ["flights:/data"]
    restart: on-failure
    stop_grace_period: 2m  # on SIGTERM it writes metrics.json and the figures before it exits

  controller:
    <<: *sitl
    command: [controller, --connect, "udpin:0.0.0.0:14540", --gcs, "udpout:groundstation:14550"]
    depends_on:
      groundstation: {condition: service_healthy}  # recording before the flight starts
    restart: on-failure

  vehicle:
    <<: *sitl
    command: [vehicle, --offboard, "udpout:controller:14540", --gcs, "udpout:groundstation:14550"]
    depends_on:
      groundstation: {condition: service_healthy}
      controller: {condition: service_started}  # the vehicle holds at t = 0 until the controller answers
    restart: "no"

  # Profile `external`: the companion controller for an autopilot outside compose (PX4 SITL on the host
  # sends its offboard traffic to UDP 14540). SET_ATTITUDE_TARGET suits PX4 >= 1.14 and ArduPilot; use
  # --output torques for PX4 <= 1.13 (README, "The bridge").
  controller-external:
    <<: *sitl
    profiles: [external]
    command: [controller, --connect, "udpin:0.0.0.0:14540", --gcs, "udpout:groundstation:14550", --output, attitude-target]
    ports: ["14540:14540/udp"]
    depends_on:
      groundstation: {condition: service_healthy}
    restart: on-failure

  # Profiles `betaflight`, `px4`, `ardupilot`: other flight stacks fly our vehicle (README, "Real flight
  # stacks"). Betaflight's own SITL firmware is built into the image: `--profile betaflight up
  # stack-betaflight` flies the scenario with it into the volume. PX4 and ArduPilot are your own images
  # or builds: our vehicle is their simulator, published on the host (PX4 SITL connects to TCP 4560 with
  # PX4_SIM_MODEL=none_iris; ArduPilot: arducopter --model JSON:127.0.0.1 with FRAME_CLASS 1, FRAME_TYPE 1).
  stack-betaflight:
    <<: *sitl
    profiles: [betaflight]
    command: [stack, betaflight, --out, /data/stack-betaflight]
    volumes: ["flights:/data"]
    restart: "no"

  physics-px4:
    <<: *sitl
    profiles: [px4]
    command: [vehicle, --physics-for, px4, --bind, 0.0.0.0, --set, airframe.frame=x, --out, /data/physics-px4]
    ports: ["4560:4560/tcp"]
    volumes: ["flights:/data"]
    restart: "no"

  physics-ardupilot:
    <<: *sitl
    profiles: [ardupilot]
    command: [vehicle, --physics-for, ardupilot, --bind, 0.0.0.0, --set, airframe.frame=x, --out, /data/physics-ardupilot]
    ports: ["9002:9002/udp"]
    volumes: ["flights:/data"]
    restart: "no"

networks:
  sitl: {}

volumes:
  flights:
    name: sitl-iasmc-flights  # DIR /data: report/flight.tlog, report/metrics.json, report/*.png

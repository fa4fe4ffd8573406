# Signing on every link: docker compose -f docker/compose.yaml -f docker/compose.signed.yaml up
# SITL_IASMC_SIGNING_KEY names the key file on the host. A compose file secret is a bind mount that
# keeps the host file's owner and mode, and the processes (uid 1000) refuse a key others can read:
#   head -c 32 /dev/urandom > signing.key && chmod 600 signing.key && sudo chown 1000 signing.key
# The command lines are compose.yaml's with --signing-key appended (tests/docker checks they match).

secrets:
  signing_key:
    file: ${SITL_IASMC_SIGNING_KEY:?set SITL_IASMC_SIGNING_KEY to the 32-byte key file}

services:
  groundstation:
    command: [gcs, --listen, "udpin:0.0.0.0:14550", --headless, --report, /data/report, --signing-key, /run/secrets/signing_key]
    secrets: [signing_key]

  controller:
    command: [controller, --connect, "udpin:0.0.0.0:14540", --gcs, "udpout:groundstation:14550", --signing-key, /run/secrets/signing_key]
    secrets: [signing_key]

  vehicle:
    command: [vehicle, --offboard, "udpout:controller:14540", --gcs, "udpout:groundstation:14550", --signing-key, /run/secrets/signing_key]
    secrets: [signing_key]

  controller-external:
    command: [controller, --connect, "udpin:0.0.0.0:14540", --gcs, "udpout:groundstation:14550", --output, attitude-target, --signing-key, /run/secrets/signing_key]
    secrets: [signing_key]

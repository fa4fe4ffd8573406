"""Betaflight 4.6's SITL firmware flying our vehicle: its build (build.py), its packets and frames
(protocol.py), its configuration (config.py) and the flight (flight.py)."""

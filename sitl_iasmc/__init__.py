"""sitl-iasmc: a MAVLink software-in-the-loop bridge for the Improved Adaptive Sliding Mode Controller."""

__version__ = "0.1.0"

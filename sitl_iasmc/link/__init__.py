"""The MAVLink edge: the only package that knows message classes (wire rounding lives in wire.py)."""

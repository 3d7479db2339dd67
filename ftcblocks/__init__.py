"""ftcblocks: fault-tolerant spacecraft attitude control as python-control blocks."""

__version__ = "0.1.0"

"""boatbench: benchmark and challenge-evaluation toolkit for boat yaw estimation.

Conventions (degrees at every edge, see docs/conventions.md):
yaw is camera-relative in [0, 360) with the PASCAL3D+ azimuth convention (0 = bow towards the
camera, 90 = port side faces the camera), heading is the compass heading of the bow.
"""

__version__ = "0.1.0"

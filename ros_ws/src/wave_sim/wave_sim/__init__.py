"""PyBullet co-simulation of the sea, ship, 3-DOF wave platform and 6-DOF Stewart platform,
with sensor and actuator models."""

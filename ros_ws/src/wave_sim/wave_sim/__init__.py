"""PyBullet co-simulation of the sea, ship, 3-DOF wave platform and 6-DOF Stewart platform,
with sensor and actuator models, fault injection and the simulator node.

May import: numpy, scipy, pybullet (lazily, world.py), wavecomp_common, stewart_controller (the
platform's geometry and kinematics), and wave_predictor in oracle.py only (the oracle is a
predictor plugin that lives with the simulator: issue 16). Imports nothing of hinf_filter or
wave_bringup.
"""

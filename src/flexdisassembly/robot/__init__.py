"""The simulated KUKA LBR iiwa 14 R820: MJCF model, reference kinematics, Cartesian controller.

Importing this package does not import MuJoCo; the functions that need it do.
"""

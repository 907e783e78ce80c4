"""Simulated stereo cameras: rendered images of the robot, published as a camera driver would."""

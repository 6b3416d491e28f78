"""From a log to forces: prescribed kinematics, the exudyn replay, Newton–Euler, the ZMP."""

"""The robot: parts, mass properties and the robot description file."""

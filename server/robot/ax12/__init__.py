"""server/robot/ax12."""

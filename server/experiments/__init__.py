"""server/experiments."""

"""server/terrain."""

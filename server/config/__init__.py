"""server/config."""

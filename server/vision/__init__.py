"""server/vision."""

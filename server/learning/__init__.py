"""The learning wizard's session (files, training) and its headless run in the simulator (§4.4.4)."""

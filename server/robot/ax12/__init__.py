"""Dynamixel AX-12A, Protocol 1.0: packets, the bus driver over pyserial, and an emulator of the bus."""

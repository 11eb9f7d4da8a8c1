"""The supervisor: its loops and ticks, validated commands, clocks, snapshot, and the interface its clients use."""

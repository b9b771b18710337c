"""The physical head: config, calibration, safety, the Dynamixel bus, the player and the CLI."""

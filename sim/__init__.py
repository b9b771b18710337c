"""A simulated Dynamixel Protocol 2.0 bus: real bytes, real control tables, motor dynamics."""

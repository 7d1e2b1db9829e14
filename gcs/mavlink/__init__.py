"""The MAVLink edge: the sans-IO codec (`codec`), PX4 wire conventions (`px4`), the transports (`udp`, `memory`),
the agent's link (`link`), signing, and PX4's flight log format (`ulog`, `flight_log`)."""

"""The MAVLink edge: PX4 wire conventions (`px4`), the frame conversions at the wire (`convert`),
and the UDP link with its non-blocking reader (`link`)."""

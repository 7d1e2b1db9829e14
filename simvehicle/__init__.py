"""A PX4-like simulated quadrotor: one OS process per vehicle, flown over MAVLink 2 / UDP.

`state` (mode, arming, failsafes; pure), `autopilot` (what the inner loop tracks per mode; pure),
`telemetry` and `params` (what goes on the wire; sans-IO), `server` (the UDP edge), `vehicle` (the
loop), `cli` (the `simvehicle` command).
"""

"""A PX4-like simulated quadrotor: one OS process per vehicle, flown over MAVLink 2 / UDP.

`state` (mode, arming, failsafes; pure), `autopilot` (what the inner loop tracks per mode; pure),
`param_table` / `params` / `param_protocol` (PX4's parameters), `telemetry` / `sensors` / `streams` (what goes
on the wire, at PX4's default rates), `ftp` (MAVLink FTP), `mission` / `mission_flight` (the mission protocol
and MISSION mode), `server` (a link's MAVLink edge), `vehicle` (the loop), `cli` (the `simvehicle` command).
"""

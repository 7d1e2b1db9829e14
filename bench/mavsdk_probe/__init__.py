"""Does the simulated vehicle behave as PX4 v1.15/1.16 does for each MAVSDK call? A probe suite, plugin by plugin.

Starts one `python -m simvehicle` (the integration harness's `start_vehicle`, with a `run_dir`, so that the vehicle
writes the ULog that PX4 keeps on its SD card), connects MAVSDK-Python 4.1 to it, and runs about 90 independent
probes. Each probe states in its docstring what PX4 does for that call; it passes when the vehicle does the same.

    core             the registry (@probe), Fail and Result, Ctx (waiting, state, flying, recovery between probes)
    info_telemetry   info.*, telemetry.* (on the ground) and telemetry.set_rate_*
    param            param.*
    action           action.* on the ground, then in flight
    offboard         offboard.*
    mission          mission.* (MissionPlan)
    mission_raw      mission_raw.* (mission, fence and rally items) and geofence.*
    logs_ftp_direct  log_files.*, ftp.*, mavlink_direct.*
    __main__         the runner: arguments, the vehicle, one probe after another, the summary and the JSON

The probes run in that order (each group registers its probes when imported). Run it from the repository root:

    python bench/mavsdk_probe [--only SUBSTRING] [--json PATH] [--list]
"""

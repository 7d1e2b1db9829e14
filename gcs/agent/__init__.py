"""`gcs agent`: one controller process per agent (MAVLink to its vehicle, Zenoh to its neighbours)."""

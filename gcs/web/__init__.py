"""`gcs web`: the formation, its errors and the communication graph in a browser, live over Zenoh or
replayed from a run directory; topology edits and Land all / Hold all from the page."""

"""`gcs sim`: the scenario's closed loop in one process, vectorised over agents, deterministic."""

"""Swarmlink's ground side: the agents, the launcher, the topology service, gcs sim, reports and the web view."""

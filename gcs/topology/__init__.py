"""Runtime topology: a versioned (W, B, gains) document on the swarm bus, served by the launcher,
applied by agents at a tick boundary and enforced by their subscriptions."""

"""The Zenoh edge: session config, key expressions, message codecs and the agent-facing bus."""

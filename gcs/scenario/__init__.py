"""Scenario files: parsed once, at the edge, into typed objects (see `model` and `loader`)."""
from .loader import ScenarioError, load_scenario, parse_scenario
from .model import AgentSpec, Scenario

__all__ = ["AgentSpec", "Scenario", "ScenarioError", "load_scenario", "parse_scenario"]

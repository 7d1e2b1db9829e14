"""Run directories: metrics (`summary`), and figures (`figures`, optional matplotlib)."""

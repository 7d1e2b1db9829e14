"""`python -m simvehicle`: the simulated vehicle's command line (simvehicle.cli)."""
import sys

from .cli import main

sys.exit(main())

"""`python -m gcs`: the `gcs` command line (gcs.cli)."""
import sys

from gcs.cli import main

sys.exit(main())

"""`python -m rotochute_sim.cli ...` runs the `rotochute` command."""

import sys

from rotochute_sim.cli.main import main

sys.exit(main())

"""`python -m sitl_iasmc`: the same command line as `sitl-iasmc`."""

import sys

from sitl_iasmc.cli import main

sys.exit(main())

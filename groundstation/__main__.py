"""`python -m groundstation`: the same as `sitl-iasmc gcs`."""

import sys

from sitl_iasmc.cli import main

sys.exit(main(["gcs", *sys.argv[1:]]))

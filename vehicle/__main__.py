"""`python -m vehicle`: the same as `sitl-iasmc vehicle`."""

import sys

from sitl_iasmc.cli import main

sys.exit(main(["vehicle", *sys.argv[1:]]))

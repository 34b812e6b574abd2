"""``python -m expertnav ...``: the same command line as the ``expertnav`` script."""

import sys

from expertnav.cli import main

sys.exit(main())

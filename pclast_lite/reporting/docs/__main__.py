"""``python -m pclast_lite.reporting.docs``: the same as ``python -m pclast_lite docs``."""

import sys

from pclast_lite.reporting.docs import main

if __name__ == "__main__":
    sys.exit(main())

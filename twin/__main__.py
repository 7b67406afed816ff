"""``python -m twin``: the ``hoist-twin`` command line."""

import sys

from twin.io.cli import main

sys.exit(main())

"""``python -m tiltlink`` is the ``tiltlink`` command (for a machine where the script is not on PATH)."""

import sys

from tiltlink.app.cli import main

sys.exit(main())

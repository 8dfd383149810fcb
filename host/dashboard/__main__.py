"""``python -m host.dashboard``: see :mod:`host.dashboard.cli`."""
import sys

from host.dashboard.cli import main

sys.exit(main())

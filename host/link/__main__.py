"""``python -m host.link``: the same command line as ``python -m host.link_emulator``."""
import sys

from host.link.cli import main

sys.exit(main())

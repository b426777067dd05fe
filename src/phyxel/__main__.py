"""``python -m phyxel`` is the ``phyxel`` command."""

import sys

from phyxel.cli import main

sys.exit(main())

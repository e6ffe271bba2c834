"""``python -m taichi_dem.cli``: the ``taichi-dem`` command."""

import sys

from .main import main

sys.exit(main())

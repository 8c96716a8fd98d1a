"""``python -m shadelab``: the ``shadelab`` command."""

import sys

from .cli import main

sys.exit(main())

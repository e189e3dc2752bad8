"""``python -m mc ...``: the same command line as the ``mc`` script."""

import sys

from .cli import main

sys.exit(main())

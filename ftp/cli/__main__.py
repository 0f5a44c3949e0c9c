"""``python -m ftp.cli``: the ``ftp`` command."""

import sys

from . import main

sys.exit(main())

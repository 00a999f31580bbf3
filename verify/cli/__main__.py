"""``python -m verify.cli``: the ``cutin`` command."""

import sys

from verify.cli import main

sys.exit(main())

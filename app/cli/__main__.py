"""``python -m app.cli``: the ``trisphere`` command."""

import sys

from app.cli import main

sys.exit(main())

"""``python -m specframe`` is the ``specframe`` command."""

import sys

from .cli import main

sys.exit(main())

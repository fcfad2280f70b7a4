"""``python -m arbitrary_time`` is ``atc-sim``."""

import sys

from .cli import main

sys.exit(main())

"""``python -m arbitrary_time`` is ``atc-sim``.

The module form puts the working folder first on ``sys.path``; it is taken off before
anything else is imported, so a file beside the user (``evil.py``, ``numba.py``) is never
imported by a name a configuration gives or a module the toolkit imports later.
"""

import os
import sys


def _drop_working_folder() -> None:
    try:
        here = os.getcwd()
    except OSError:
        here = None
    if sys.path and sys.path[0] in ("", here):
        del sys.path[0]


_drop_working_folder()

from .cli import main  # noqa: E402

sys.exit(main())

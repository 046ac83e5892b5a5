"""``python -m valvepetsc`` → :func:`valvepetsc.cli.main`."""

import sys

from valvepetsc.cli import main

sys.exit(main())

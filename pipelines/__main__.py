"""``python -m pipelines`` is the ``tsunami`` CLI."""

import sys

from pipelines.cli import main

sys.exit(main())

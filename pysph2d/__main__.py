"""`python -m pysph2d` is the `pysph2d` command."""

import sys

from .cli import main

sys.exit(main())

"""``python -m facetex``: the command line."""

import sys

from facetex.cli import main

sys.exit(main())

"""``python -m rankrl`` runs the console script."""

import sys

from rankrl.cli import main

sys.exit(main())

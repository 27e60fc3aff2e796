"""``python -m kctrack`` runs the command line."""

import sys

from kctrack.cli import main

sys.exit(main())

"""``python -m mtgnav.cli ...``."""

import sys

from mtgnav.cli import main

sys.exit(main())

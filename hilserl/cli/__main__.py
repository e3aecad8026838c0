"""``python -m hilserl.cli``."""

import sys

from hilserl.cli import main

sys.exit(main())

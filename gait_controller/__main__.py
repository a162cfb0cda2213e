"""`python -m gait_controller` is `hexgait`."""

import sys

from gait_controller.cli import main

sys.exit(main())

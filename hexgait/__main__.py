"""`python -m hexgait` is `hexgait`."""

import sys

from hexgait.cli import main

sys.exit(main())

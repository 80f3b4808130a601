"""``python -m saros_drake.hil.epos_mock``: the same as ``saros epos-mock``."""

import sys

from saros_drake.hil.epos_mock.cli import main

sys.exit(main())

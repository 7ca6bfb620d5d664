"""``python -m mpc_casadi`` is the ``mpc-casadi`` command."""

import sys

from .cli import main

sys.exit(main())

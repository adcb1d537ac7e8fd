"""``python -m cildrive``: the command line."""

from __future__ import annotations

import sys

from cildrive.cli.main import main

sys.exit(main())

"""``python -m explorer.cli``: the command line."""

import sys

from explorer.cli.commands import main

sys.exit(main())

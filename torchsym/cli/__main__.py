"""``python -m torchsym.cli``: the ``torchsym`` command."""

import sys

from torchsym.cli import main

sys.exit(main())

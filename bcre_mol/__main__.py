"""``python -m bcre_mol``: the same as the ``bcre-mol`` command."""
import sys

from bcre_mol.cli import main

sys.exit(main())

"""``python -m gustloads.cli``: the same as the ``gustloads`` command."""

from gustloads.cli import main

main()

"""``python -m wmrsim`` runs the command line."""

from wmrsim.cli import main

main()

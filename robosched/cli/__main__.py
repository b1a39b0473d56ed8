"""``python -m robosched.cli`` runs the command line, as the console script does."""

from robosched.cli import main

main()

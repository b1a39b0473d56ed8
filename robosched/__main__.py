"""``python -m robosched`` runs the command line."""

from robosched.cli import main

main()

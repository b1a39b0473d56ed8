"""``python -m robosched`` runs the command line."""

from robosched.launch import main

main()

"""``python -m shaketable`` runs the command line."""

from .cli import main

main()

"""``python -m shaketable`` runs the command line."""

from .cli import run

if __name__ == "__main__":  # importing the module (Sphinx autosummary does) must not run it
    run()

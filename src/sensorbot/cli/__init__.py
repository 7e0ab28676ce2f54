"""Command-line tools besides the Hydra app."""

"""One module per CLI sub-command (see harness/cli.py)."""

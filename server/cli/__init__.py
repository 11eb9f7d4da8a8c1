"""`hexroad ...`: the command line, one module per verb (main.py builds the parser)."""

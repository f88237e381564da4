"""The `objattn` subcommands, one module per group (cli.py builds the parser
from their `add_parsers` and runs them)."""

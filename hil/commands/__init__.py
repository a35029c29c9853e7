"""`emb-hil` subcommands, one module each (discovered by :mod:`hil.cli`)."""

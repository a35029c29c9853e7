"""`emb-hil bench` targets, one module each (discovered by :mod:`hil.commands.bench`)."""

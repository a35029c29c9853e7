"""`emb-hil bench` targets, one module each (discovered by :mod:`bench._command`)."""

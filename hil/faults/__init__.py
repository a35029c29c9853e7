"""Breaking frames on purpose: the ``--fault SPEC`` grammar (:mod:`.spec`), a python-can
bus that applies a plan to any bus (:mod:`.injector`), what a node's injector did
(:mod:`.summary`) and a bounded babbling node for load tests (:mod:`.babbler`)."""

"""`emb-hil run`: the nodes over a CAN bus as processes or threads (:mod:`.hosts`), the
run's life cycle and recording (:mod:`.loop`), and its summary (:mod:`.summary`)."""

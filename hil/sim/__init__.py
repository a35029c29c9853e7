"""The closed loop in one process (scenario, controller, plant; :mod:`.closed_loop`),
the full bus contract inside it (:mod:`.loop_adapter`) and the tracking metrics of a
run (:mod:`.metrics`)."""

"""Time in the loop: lockstep and realtime pacing and the node clocks (:mod:`.clock`),
which CPUs a run uses and how its processes wait (:mod:`.placement`), and the
per-cycle record behind the realtime overrun diagnosis (:mod:`.diagnosis`)."""

"""Report figures as PNG (matplotlib, Agg): the closed loop (:mod:`.closed_loop`, the
paper's Figs. 7-9), the open loop (:mod:`.open_loop`, Fig. 4) and a fault run against
the fault-free run (:mod:`.faults`)."""

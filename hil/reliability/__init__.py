"""What faults do to the loop: the real ECU and corner under a fault plan in one
process (:mod:`.loop`), the reliability report of fault experiments (:mod:`.report`)
and the E2E detection coverage (:mod:`.e2e_coverage`)."""

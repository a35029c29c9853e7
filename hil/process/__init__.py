"""Child processes of a command: start, watch, stop (:mod:`.supervisor`), and the
temporary directories a command killed with SIGKILL leaves behind (:mod:`.leftovers`)."""

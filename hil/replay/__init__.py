"""Replay of recorded CAN logs: onto a bus with their timing (:mod:`.bus`), into the ECU
(:mod:`.ecu`) or the corner (:mod:`.plant`) with the outputs compared frame by frame
(:mod:`.report`), and the reference logs under can/logs/ (:mod:`.reference_logs`)."""

"""CAN logs in python-can formats, chosen by file suffix: written by the recorder
(:mod:`.writer`) and read back strictly (:mod:`.reader`)."""

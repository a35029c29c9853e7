"""The EMB ECU as it would ship: integer-only task path, COM with E2E, state machine.

The float reference controller lives beside it as the design-time oracle.
"""

"""The harness: buses, processes, clocks, logging, replay, scenarios, metrics, CLI."""

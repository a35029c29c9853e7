"""The harness: the `emb-hil` command line and everything it drives.

Folders by idea, lowest first (each may import only those above it in this list, as the
import-linter contracts in pyproject.toml check):

* :mod:`hil.process`  child processes and temporary directories of a command;
* :mod:`hil.timing`   clocks, pacing, CPU placement, overrun diagnosis;
* :mod:`hil.faults`   the ``--fault SPEC`` grammar and the fault-injecting bus;
* :mod:`hil.bus`      which python-can bus, the servers behind it, emb-mesh, bus load;
* :mod:`hil.logs`     CAN logs written and read by file suffix;
* :mod:`hil.scenarios` the clamp-force requests a VCU plays;
* :mod:`hil.firmware` the C ECU cross-built for a Cortex-M4: size, stack, QEMU runs;
* :mod:`hil.nodes`    the bus nodes (plant, ECU, VCU) and the bus monitor;
* :mod:`hil.sim`      the one-process closed loop and its metrics;
* :mod:`hil.replay`   logs replayed onto a bus or into the ECU and the corner;
* :mod:`hil.reliability` measured reactions to faults, the reliability report;
* :mod:`hil.run`      `emb-hil run`: the nodes as processes, recorded and summarised;
* :mod:`hil.plots`    report figures (PNG);
* :mod:`hil.commands` one module per subcommand.
"""

"""The nodes of the HIL loop: brake corner (plant), ECU, VCU, and the bus monitor.

Each node's logic is a class testable in one process (:mod:`hil.nodes.corner`,
:mod:`hil.nodes.ecu`, :mod:`hil.nodes.vcu`); :class:`hil.nodes.base.NodeRunner` binds
one to a python-can bus in lockstep or realtime mode; :mod:`hil.nodes.main` is the
thin process wrapper (``python -m hil.nodes.main plant|ecu|vcu``);
:mod:`hil.run.hosts` starts the three as processes or threads for `emb-hil run`.
"""

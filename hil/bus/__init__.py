"""The CAN bus the nodes share: which python-can interface (:mod:`.selection`), the bus a
command owns and its server (:mod:`.managed`, :mod:`.server`), the serverless
``emb-mesh`` interface (:mod:`.mesh`, wire format in :mod:`.mesh_wire`) and the
worst-case bus load of the DBC's cyclic frames (:mod:`.load`)."""

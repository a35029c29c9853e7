"""Benchmark nodes, plugged into the node registry by entry point (group
``emb_hil.nodes``): an echo node (the bus round trip) and null nodes (the loop's
frames with no work)."""

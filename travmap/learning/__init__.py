"""Learning: simulated runs -> samples (``dataset``), and the paper's training protocols (``training``).

Like the session, it wires every stage (sim, mapping, surface, adhesion), so it sits above them.
"""

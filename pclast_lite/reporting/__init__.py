"""Turning records into lessons: the paper's own numbers (:mod:`.paper`), Table 1 assembled and
its claims checked (:mod:`.tables`), and the maze plots (:mod:`.plotting`)."""

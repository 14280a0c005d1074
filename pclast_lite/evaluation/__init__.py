"""Measuring what was learned: the episode harness that scores any agent on start/goal pairs
(:mod:`.harness`: success, SPL, failure outcomes) and the metrics of a representation
(:mod:`.metrics`: probes, k-means, fragmentation, rank correlation with the geodesic)."""

"""Offline datasets, each one long random walk: the mazes' (:mod:`.maze`, paper §4.1), the
exogenous-noise maze's (:mod:`.exo`, §4.6) and the planar arm's (:mod:`.arm`); the validated
archive format they share (:mod:`.archive`)."""

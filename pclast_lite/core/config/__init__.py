"""Every stage's configuration, one frozen dataclass per stage, and the :class:`Settings` of a
profile that holds them all (:mod:`.settings`, the one reader of ``PCLAST_PROFILE``).

Import each from its module: :mod:`.representation`, :mod:`.planning`, :mod:`.baselines`,
:mod:`.studies`, :mod:`.settings` (and :mod:`.base`, the shared base class and checks).
"""

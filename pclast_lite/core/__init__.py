"""The plumbing every stage shares: configuration (:mod:`.config`), atomic files and checksums
(:mod:`.io`), the cache of datasets and checkpoints (:mod:`.cache`), the device and thread count
(:mod:`.device`), seeding (:mod:`.seeding`), progress bars (:mod:`.progress`) and where
notebooks write figures and results (:mod:`.outputs`)."""

"""The contrastive and classification objectives of notebook 07's comparison (paper §4.6):
DRIML (:mod:`.driml`), HOMER (:mod:`.homer`) and CURL (:mod:`.curl`)."""

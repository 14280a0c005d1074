"""The paper's experiments as resumable runs: the planner rows of Table 1 (:mod:`.planner_rows`),
the baselines' Table 1 sweep (:mod:`.table1`), the ablations of §4.7 (:mod:`.ablations`), the
exogenous-noise study (:mod:`.exo_study`, :mod:`.distractors`), the planar arm
(:mod:`.arm_study`), the planner's decomposition (:mod:`.decomposition`) and the shipped models
(:mod:`.shipped`), on one runner (:mod:`.runner`, :mod:`.cli`)."""

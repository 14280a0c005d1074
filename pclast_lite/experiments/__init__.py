"""The paper's experiments as resumable runs: the planner rows of Table 1 (:mod:`.planner_rows`),
the baselines' Table 1 sweep (:mod:`.sweep`), the ablations of §4.7 (:mod:`.ablations`), the
exogenous-noise study (:mod:`.exo_study`) and the planar arm (:mod:`.arm_study`)."""

"""Planning in the learned latent space (paper §3.5, Algorithms 1-2): the low-level solvers and
costs (:mod:`.low_level`, CEM and Adam through δ), the abstraction levels and their graphs
(:mod:`.hierarchy`), and the agent that plans and acts (:mod:`.planner`)."""

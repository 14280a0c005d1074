"""The model-free baselines of paper Table 1: PPO, CQL and RIG with image, ACRO and PCLaSt inputs.

* :mod:`~pclast_lite.baselines.features`: pixel indices, representation tables, first layers;
* :mod:`~pclast_lite.baselines.goal_env`: the mazes as the learners train in them;
* :mod:`~pclast_lite.baselines.agent`: a policy in the planning harness, learning curves;
* :mod:`~pclast_lite.baselines.ppo`, :mod:`~pclast_lite.baselines.cql`,
  :mod:`~pclast_lite.baselines.vae` and :mod:`~pclast_lite.baselines.rig`: the learners.

:mod:`pclast_lite.experiments.table1` runs them over mazes and seeds.
"""

from pclast_lite.baselines.agent import LearningCurve, PolicyAgent, curve_pairs
from pclast_lite.baselines.cql import train_cql
from pclast_lite.baselines.features import representation_table
from pclast_lite.baselines.ppo import train_ppo
from pclast_lite.baselines.rig import train_rig
from pclast_lite.baselines.vae import get_vae_table, train_vae

__all__ = [
    "LearningCurve",
    "PolicyAgent",
    "curve_pairs",
    "get_vae_table",
    "representation_table",
    "train_cql",
    "train_ppo",
    "train_rig",
    "train_vae",
]

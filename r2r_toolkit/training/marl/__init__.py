"""Multi-agent learners on the per-roller view: each roller an agent, acting on its own observation.

``algo=mappo`` (PPO, centralised critic), ``algo=ippo`` (PPO, local critic), ``algo=isac`` (SAC,
local critics) and ``algo=masac`` (SAC, centralised critics) differ only in the options of
:class:`~r2r_toolkit.config.algos.MARLOptions` (``update``, ``critic``); all train one actor per
parameter group (shared by every roller by default, so the policy runs on a line of any length)
through the toolkit's lines seen as rollers (:mod:`.lines`: the batched torch line or the
PettingZoo parallel env), and write a deployable per-roller policy scored by ``controller=marl``.
"""

from r2r_toolkit.training.learners import Learner

_RUN = "r2r_toolkit.training.marl.run"

#: every multi-agent learner: one set of functions, the options say which algorithm
MARL = Learner(f"{_RUN}:validate", f"{_RUN}:train", resume_fn=f"{_RUN}:resume_point", model_fn=f"{_RUN}:model_file",
               controller="marl", curve_file="curve.csv", scores_in_train=False, run_dir_from_hydra=True,
               model_label="marl")
MAPPO = IPPO = ISAC = MASAC = MARL

__all__ = ["MARL", "MAPPO", "IPPO", "ISAC", "MASAC"]

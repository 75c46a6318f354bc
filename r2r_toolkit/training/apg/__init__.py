"""Analytic policy gradients through the differentiable line (``algo=apg``).

:mod:`.policy` the anchored actor, :mod:`.trainer` the rollouts, the update and the artefacts,
:mod:`.run` the learner ``r2r train`` runs (:data:`.run.APG`). Importing this package loads no torch.
"""

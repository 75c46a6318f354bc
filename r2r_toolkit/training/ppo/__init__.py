"""rsl-rl PPO on the batched torch line: thousands of lines per update, CPU or GPU.

:func:`train_ppo` builds an :class:`~r2r_toolkit.envs.rsl_rl_env.R2RVecEnv` (centralised or
per-roller view) with the curriculum of ``conf/curriculum/`` switched inside the env by
training progress, runs rsl-rl's ``OnPolicyRunner``, and leaves in the run folder:

=========================  =================================================================
``learning_curve.csv``     one row per PPO iteration: env steps, mean training episode
                           reward, losses, action std, curriculum phase, steps/s
``checkpoints/model_*.pt`` rsl-rl checkpoints (actor, critic, optimiser), written atomically
``policy.pt``/``.json``    the deterministic actor as plain tensors plus its JSON architecture, loaded by
                           :class:`~r2r_toolkit.controllers.ppo_policy.PPOPolicyController` (a :class:`Controller`, for ``r2r eval``):
                           with ``algo.keep_best`` the scoring with the best validation score
                           (case episodes on other seeds), else the last; ``policy_last.pt``
                           is always the last
``eval_curve.csv``         with ``algo.eval_interval`` > 0: the deterministic policy's score on
                           the case (test and validation seeds) against env steps and wall time
``summary.json``           config, wall time, and the nominal-case score of the policy against
                           feed-forward only (same seeds)
=========================  =================================================================

Run from the shell with ``r2r train algo=ppo [overrides]`` or, without the CLI,
``python -m r2r_toolkit.training.ppo [overrides]`` (the same ``train`` config), e.g.
``python -m r2r_toolkit.training.ppo algo.num_envs=1024 algo.max_iterations=100``. The options
and their defaults: :class:`~r2r_toolkit.config.algos.PPOOptions`.

One module per concern:

=================  ==========================================================================
:mod:`.validation` the options checked before any work, and rsl-rl's train config from them
:mod:`.training`   :func:`train_ppo`: a run start to finish, or continued from its checkpoint
:mod:`.runner`     rsl-rl's runner with atomic, weights-only checkpoints; finding them to resume
:mod:`.logger`     the CSV log writer behind ``learning_curve.csv``
:mod:`.schedule`   the linear learning-rate decay (``algo.lr_final``)
:mod:`.scoring`    scoring a policy on a case's seeded episodes; the evaluation curve and the kept policy
:mod:`.export`     the deterministic actor as plain tensors plus JSON (``policy.pt``, ``policy.json``)
:mod:`.entry`      ``python -m r2r_toolkit.training.ppo``
=================  ==========================================================================

Every file a run writes goes through :func:`r2r_toolkit.training.checkpoint.atomic_write_bytes`
(a temporary file, fsync'd, then renamed).
"""

from r2r_toolkit.controllers.ppo_policy import PPOConfigError, load_weights_only
from r2r_toolkit.training.ppo.entry import main
from r2r_toolkit.training.ppo.export import export_policy, plain_actor_data
from r2r_toolkit.training.ppo.logger import CSV_LOGGER, CsvLogWriter, column_name
from r2r_toolkit.training.ppo.runner import latest_rsl_rl_checkpoint, resume_point, runner_class
from r2r_toolkit.training.ppo.schedule import LinearLR
from r2r_toolkit.training.ppo.scoring import VALIDATION_SEED_OFFSET, EvalTracker, nominal_score, torch_score
from r2r_toolkit.training.ppo.training import CONFIG_FILE, train_ppo
from r2r_toolkit.training.ppo.validation import (
    ALGO_KEYS,
    check_algo,
    rsl_rl_train_cfg,
    total_env_steps,
    validate_ppo,
)

__all__ = [
    "ALGO_KEYS", "CONFIG_FILE", "CSV_LOGGER", "CsvLogWriter", "EvalTracker", "LinearLR", "PPOConfigError",
    "VALIDATION_SEED_OFFSET", "check_algo", "column_name", "export_policy", "latest_rsl_rl_checkpoint",
    "load_weights_only", "main", "nominal_score", "plain_actor_data", "resume_point", "rsl_rl_train_cfg",
    "runner_class", "torch_score", "total_env_steps", "train_ppo", "validate_ppo",
]

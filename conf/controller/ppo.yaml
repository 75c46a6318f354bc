# A trained rsl-rl PPO policy (weights-only export + JSON architecture, deterministic mean):
#   r2r eval controller=ppo checkpoint=<PPO run dir | its policy.pt>
_target_: r2r_toolkit.controllers.ppo_policy.PPOPolicyController
_partial_: true
checkpoint: ${checkpoint}
model: best      # best (policy.pt: the best-validation iterate with algo.keep_best) | last (policy_last.pt)

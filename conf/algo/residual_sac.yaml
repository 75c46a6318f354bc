# SAC made to learn this line (issue: every paper-recipe SAC scored worse than its feed-forward).
# The same batched SAC update as algo=fast_sac; only what the learner owns differs, each choice a
# cause shown in docs/sac_diagnosis.md by a controlled comparison (r2r ablate ablation=<name>):
#   - the networks see the tracking errors in mN-scale units (symlog(error / unit)), not /40 N;
#   - the critic regresses on symlog(10 r): linear near the operating point, logarithmic for the
#     quadratic penalties of far-off states, so these no longer dominate its loss;
#   - the warm-up stays near the operating point: Gaussian residuals (std 0.1) around the
#     feed-forward; the deployed policy is anchored (zero residual on the reference).
# The plant, the task's observation and reward, the noise, the metrics and the cases are the task's.
# Only what differs from algo=fast_sac is here (the rest: FastSACOptions, r2r_toolkit/config/algos.py).
#   r2r train algo=residual_sac curriculum=three_phase seed=43
defaults:
  - fast_sac
  - _self_

label: residual_sac
total_timesteps: 100000   # env steps: about 5 min on one core (docs/results.md, residual_sac_fresh_seeds)
net_arch: [64, 64]
bf16: false               # fp32: a bf16 Q of ~10 has a 0.06 ulp, coarser than the differences fine control is worth
learning_starts: 5000
# init_ent_coef and init_log_std stay SB3's start (alpha_0 1, std 1): with the compressed critic reward it
# measured better than a narrow start (alpha_0 0.01, std 0.135): ablation=residual_v1
warmup: gaussian          # std warmup_std (0.1, fast_sac's)
reward_scale: 10.0
reward_transform: symlog
eval_on: final            # select on the target distribution: the same fixed episodes at every evaluation (eval_on=phase
                          # changes the episodes with each phase, so the best model is the one met in the easiest phase)
selection_episodes: 20    # 20 fixed selection episodes (a third carry a reference step)
anchor: deploy            # the deployed policy gives zero residual on the reference (the feed-forward holds it exactly)
obs_transform:
  tension_error: 0.05     # N: a 5 mN error is 0.1 at the network's input
  velocity_error: 1.0e-4  # m/s

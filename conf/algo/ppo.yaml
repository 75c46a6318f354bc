# rsl-rl PPO on the batched torch line (r2r_toolkit.training.ppo). Every value is an override:
#   python -m r2r_toolkit.training.ppo algo.num_envs=4096 algo.device=cuda algo.view=per_roller
# Env steps of a run = max_iterations * num_steps_per_env * num_envs (line steps; the
# per-roller view has N agents per line). The paper trains SAC for 500k steps on one line.
_target_: r2r_toolkit.training.learners.RslRlPPO   # the learner (validate + train)
name: ppo
label: ppo
view: centralised          # centralised (one policy for the line) | per_roller (shared, N agents/line)
local_ratio: 0.0           # per_roller: weight of each roller's own reward share, in [0, 1]
num_envs: 512              # lines simulated at once
num_steps_per_env: 128     # rollout length per line per iteration (32/64: noisier updates, ended lower)
max_iterations: 30         # PPO iterations (30 x 128 x 512 = 1.97 M line steps)
device: cpu                # cpu | cuda | cuda:0 ...
dtype: float32             # plant state: float32 | float64
torch_threads: 1           # torch.set_num_threads (CPU)
save_interval: 20          # iterations between checkpoints (the last is always saved)
init_at_random_ep_len: true  # stagger the first episodes so resets spread over time
eval_episodes: 10          # nominal-case episodes scored at the end (0: skip)
eval_interval: 3           # score the deterministic policy on the case every this many iterations (0: never); eval_curve.csv
lr_final: null             # schedule fixed: rate reached linearly at the last iteration (null: constant; 1e-5 did not help)
keep_best: true            # policy.pt = the scoring with the best validation score (other seeds); policy_last.pt = last
verbose: false             # print rsl-rl's per-iteration report
actor:
  hidden_dims: [128, 128]
  activation: elu
  obs_normalization: true  # needed: tension errors are ~1e-3 of the raw obs scale
  init_std: 0.05           # Gaussian std of the normalised action (fixed 0.05 beat a learned 0.02 at every scoring)
  learn_std: false         # false: the std stays at init_std for the whole run (true: learned, starting there)
  min_std: null            # floor of the learned std (null: none; rsl-rl clamps it in each forward)
  output_gain: 0.01        # scale of the initial mean head (0.01: starts at feed-forward only)
critic:
  hidden_dims: [128, 128]
  activation: elu
  obs_normalization: true
algorithm:                 # rsl_rl.algorithms.PPO arguments
  learning_rate: 1.0e-4   # 3e-5 learns slower and no better; 3e-4 drifts off feed-forward
  num_learning_epochs: 5
  num_mini_batches: 4
  clip_param: 0.2
  gamma: 0.99
  lam: 0.95
  value_loss_coef: 1.0
  entropy_coef: 0.0
  max_grad_norm: 1.0
  use_clipped_value_loss: true
  schedule: fixed          # fixed | adaptive (KL-driven: with std 0.02 it raised the rate to 1e-2 and diverged)
  desired_kl: 0.01

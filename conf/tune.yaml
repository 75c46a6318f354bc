# `r2r tune controller=<lqr|mpc|pi>`: grid search of a baseline's weights on the nominal case
# (the paper tuned its baselines on Test Case 1), scored by the mean episode reward.
defaults:
  - plant: three_section
  - task: paper
  - case: nominal
  - controller: lqr
  - _self_

checkpoint: null
objective: episode_reward   # a metric of metrics.json; maximised (reward) or minimised (others)
maximize: true
episodes: 3                 # episodes per grid point (overrides case.n_episodes)
grids:                      # parameter -> values, per controller config
  lqr: {q_tension: [10.0, 100.0, 1000.0, 10000.0], q_velocity: [0.0, 1.0, 10.0], r: [0.01, 0.1, 1.0]}
  lqr_ema: {q_tension: [10.0, 100.0, 1000.0, 10000.0], q_velocity: [0.0, 1.0, 10.0], r: [0.01, 0.1, 1.0]}
  mpc: {q_tension: [100.0, 1000.0, 10000.0], r: [0.01, 0.1, 1.0]}
  pi: {kp: [10.0, 30.0, 100.0, 300.0], ki: [30.0, 100.0, 300.0, 1000.0], kv: [0.0, 10.0, 30.0]}

hydra:
  run:
    dir: runs/tune/${hydra.runtime.choices.controller}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false

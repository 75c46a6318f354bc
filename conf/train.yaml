# `r2r train`: a learner (algo=, conf/algo/) trained with a curriculum, e.g.
#   r2r train curriculum=three_phase seed=43      # apg (the default, model-based): 100 iterations, best and last models beside LQR and MPC
#   r2r train algo=sac curriculum=three_phase seed=43   # the paper's recipe: SB3 SAC on the centralised env, 500k steps
#   r2r train algo=residual_sac seed=43           # the model-free SAC that learns this line (docs/sac_diagnosis.md)
#   r2r train -m seed=42,43,44
#   r2r train algo=fast_sac seed=43               # the same SAC, batched (algo.seeds x algo.curricula in lockstep)
#   r2r train algo=ppo                            # rsl-rl PPO on the batched torch line
#   r2r train resume=<run dir>                    # the saved run's own learner continues it
defaults:
  - plant: three_section
  - task: paper
  - algo: apg   # analytic policy gradients (docs/apg.md); algo=sac is the paper's recipe (SB3 SAC), algo=residual_sac the model-free one that learns
  - curriculum: three_phase
  - _self_
  - preset: paper     # budget preset (conf/preset/): paper | quick; applied after this file
  - optional preset_algo: ${preset}_${algo}   # the learner's part of the preset (conf/preset_algo/quick_<algo>.yaml)

seed: 42                 # python, numpy, torch, envs and the learner
resume: null             # a run dir to continue to the same total_timesteps
torch_threads: 1         # torch.set_num_threads
progress_bar: true       # tqdm bar with phase and ETA
verbose: 1               # the learner's verbosity (console logs; SB3's for algo=sac)
eval:                    # the SAC learners' evaluations during training (algo=ppo: algo.eval_interval)
  freq: 5000             # env steps between evaluations
  n_episodes: 5          # deterministic selection episodes on the current phase's distribution
  seed: 100000           # added to `seed`: the selection episodes' own stream (the same episodes at every evaluation)
  baselines: true        # fast SAC learners: LQR and feed-forward scored on the same episodes (curve columns)
checkpoint:              # the SAC learners' checkpoints (algo=ppo: algo.save_interval)
  freq: 10000            # env steps between full checkpoints (model, buffer, state)
  keep: 2                # most recent checkpoints kept
final_eval:
  enabled: true          # score the run's models on the test cases through the evaluation harness (every learner)
  cases: [nominal, step] # conf/case/<name>.yaml
  n_episodes: null       # null: the case's own count (10, the paper's)
  models: [best, last]   # best (chosen on the selection episodes) and last model, labelled sac and sac_last
  baselines: [lqr, mpc]  # conf/controller entries scored in the same evaluations (the same episodes)

hydra:
  run:
    dir: runs/train/${curriculum.name}_s${seed}_${now:%Y%m%d_%H%M%S}
  sweep:
    dir: runs/train_multi/${curriculum.name}_${now:%Y%m%d_%H%M%S}
    subdir: s${seed}
  job:
    chdir: false

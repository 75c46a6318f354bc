# `r2r train`: SB3 SAC on the centralised env with a curriculum, e.g.
#   r2r train curriculum=three_phase seed=43
#   r2r train -m seed=42,43,44
#   r2r train resume=<run dir>
defaults:
  - plant: three_section
  - task: paper
  - algo: sac
  - curriculum: three_phase
  - _self_
  - preset: paper     # budget preset (conf/preset/): paper | quick; applied after this file

seed: 42                 # python, numpy, torch, envs and SB3
resume: null             # a run dir to continue to the same total_timesteps
torch_threads: 1         # torch.set_num_threads
progress_bar: true       # tqdm bar with phase and ETA
verbose: 1               # SB3 verbosity (console logs)
eval:
  freq: 5000             # env steps between evaluations
  n_episodes: 5          # deterministic episodes on the current phase's distribution
  seed: 100000           # added to `seed` for the eval env
checkpoint:
  freq: 10000            # env steps between full checkpoints (model, buffer, state)
  keep: 2                # most recent checkpoints kept
final_eval:
  enabled: true          # score best model on the test cases through the evaluation harness
  cases: [nominal, step] # conf/case/<name>.yaml
  n_episodes: null       # null: the case's own count (10, the paper's)

hydra:
  run:
    dir: runs/train/${curriculum.name}_s${seed}_${now:%Y%m%d_%H%M%S}
  sweep:
    dir: runs/train_multi/${curriculum.name}_${now:%Y%m%d_%H%M%S}
    subdir: s${seed}
  job:
    chdir: false

# `r2r export checkpoint=<run dir|.zip>`: the deterministic actor as ONNX and numpy weights.
# A multi-agent run (algo=mappo...): the per-roller policy, ONNX input `local` (batch, rollers, 12).
defaults:
  - override hydra/job_logging: stdout
  - _self_

checkpoint: null         # run dir (best model, else last) or a .zip; a multi-agent run dir or its .npz: its per-roller policy
model: best              # multi-agent runs: best | last
out_dir: null            # default: <run dir>/export (or next to the .zip)
onnx: true               # needs the `export` extra (onnx, onnxruntime)
n_verify: 256            # observations checked against SB3 predict(deterministic=True)
atol: 1.0e-5             # max allowed |action difference|
seed: 0                  # of the verification observations

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false

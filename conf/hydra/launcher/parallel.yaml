# Several runs at once on this machine (hydra-joblib-launcher, `pip install r2r-toolkit[joblib]`).
# hydra.launcher.n_jobs=3 sets how many; keep torch_threads * n_jobs <= the number of cores.
defaults:
  - joblib

n_jobs: 2
backend: loky

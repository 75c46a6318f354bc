# One run after another in this process (Hydra's basic launcher): the default.
defaults:
  - basic

# Stable-Baselines3 SAC as the paper trains it (Sec. 2.4-2.5, appendix). Its values are the
# defaults of SacSchema (r2r_toolkit/config/schema.py, stated there once with units); every one
# is an override: algo.total_timesteps=20000, algo.net_arch=[64,64], algo.learning_starts=200, ...
defaults:
  - base_algo
  - _self_

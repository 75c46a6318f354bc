# Stable-Baselines3 SAC as the paper trains it (Sec. 2.4-2.5, appendix). Every value is an
# override: algo.total_timesteps=20000, algo.net_arch=[64,64], algo.learning_starts=200, ...
defaults:
  - base_algo
  - _self_

_target_: r2r_toolkit.training.learners.SB3SAC   # the learner (validate + train)
name: sac
label: sac
total_timesteps: 500000   # env steps per seed
learning_rate: 3.0e-4     # Adam, actor, critics and temperature
gamma: 0.99
tau: 0.005                # Polyak factor of the target critics
batch_size: 256
buffer_size: 1000000
learning_starts: 10000    # uniform random actions in [-1, 1]^N before the first update
train_freq: 1             # env steps between updates
gradient_steps: 1         # updates per env step
ent_coef: auto            # automatic temperature tuning
target_entropy: null      # null: -N (minus the action dimension), as the paper
net_arch: [256, 256, 256] # hidden layers of the actor and of both critics
activation: elu           # elu | relu | tanh
ortho_init: true          # orthogonal init of every Linear layer, biases zero
hidden_gain: 1.4142135623730951  # sqrt(2), hidden layers
actor_out_gain: 0.01      # mean and log-std heads
critic_out_gain: 1.0      # Q-value outputs
n_envs: 1                 # parallel training envs (DummyVecEnv)
device: cpu               # cpu | cuda | auto

"""The paper's SAC as one batched computation: E runs in lockstep, SB3's update step for step."""

from r2r_toolkit.training.fast_sac.buffer import ReplayBuffer
from r2r_toolkit.training.fast_sac.sac import BatchedSAC, SACHyper
from r2r_toolkit.training.fast_sac.trainer import FastSACTrainer, RunSpec, Schedule, save_actor

__all__ = ["BatchedSAC", "FastSACTrainer", "ReplayBuffer", "RunSpec", "SACHyper", "Schedule", "save_actor"]

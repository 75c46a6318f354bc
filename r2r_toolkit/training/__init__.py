"""Training: SB3 SAC with curricula as data, atomic checkpoints and resume, policy export.

Heavy imports (torch, SB3) happen inside the functions that need them.
"""

from r2r_toolkit.training.curriculum import Curriculum, CurriculumError, Phase, curriculum_from_cfg

__all__ = ["Curriculum", "CurriculumError", "Phase", "curriculum_from_cfg"]

"""The paper's task: references, observation, reward, action mapping, batched core."""

from r2r_toolkit.task.action import apply_action
from r2r_toolkit.task.line_task import TERMINATION_REASONS, ActionError, LineTask, StepResult
from r2r_toolkit.task.observation import (
    LOCAL_OBS_SIZE,
    centralised_observation,
    local_observation,
    observation_size,
)
from r2r_toolkit.task.references import (
    Reference,
    ReferenceConfigError,
    ReferenceDistribution,
    ReferenceSchedule,
    ReferenceStep,
    reference_from_dict,
)
from r2r_toolkit.task.reward import RewardTerms, line_reward, local_reward, reward_terms
from r2r_toolkit.task.spec import RewardSpec, TaskConfigError, TaskSpec

__all__ = [
    "LOCAL_OBS_SIZE", "TERMINATION_REASONS", "ActionError", "LineTask", "Reference",
    "ReferenceConfigError", "apply_action", "ReferenceDistribution", "ReferenceSchedule", "ReferenceStep",
    "RewardSpec", "RewardTerms", "StepResult", "TaskConfigError", "TaskSpec",
    "centralised_observation", "line_reward", "local_observation", "local_reward",
    "observation_size", "reference_from_dict", "reward_terms",
]

"""Pre/post-processing pipelines of Discrete Policy, saved with every checkpoint.

Pre: rename -> add batch dim -> check the instruction -> tokenize it (the text encoder's own tokenizer) -> device ->
normalize with dataset stats. Post: unnormalize -> CPU.
"""

from __future__ import annotations

from typing import Any

import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.processor import (
    ComplementaryDataProcessorStep,
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStepRegistry,
    TokenizerProcessorStep,
    make_default_policy_processor_steps,
    make_policy_processor_pipelines,
)

from .configuration_discrete import DiscreteConfig


@ProcessorStepRegistry.register(name="discrete_require_task")
class RequireTaskProcessorStep(ComplementaryDataProcessorStep):
    """Fails with a clear message when a language-conditioned policy receives no or an empty instruction (`task`)."""

    def complementary_data(self, complementary_data: dict[str, Any]) -> dict[str, Any]:
        task = complementary_data.get("task")
        if task is None or (isinstance(task, (list, tuple)) and any(t is None for t in task)):
            raise ValueError(
                "Discrete Policy is language-conditioned (use_language=True) but the batch has no 'task' "
                "instruction. Datasets provide it per frame; envs must give `task_description`. To train without "
                "language, set --policy.use_language=false."
            )
        tasks = [task] if isinstance(task, str) else list(task)
        empty = [i for i, t in enumerate(tasks) if not str(t).strip()]
        if empty:
            episodes = complementary_data.get("episode_index")
            if episodes is not None:
                episodes = torch.as_tensor(episodes).reshape(-1).tolist()
                where = f"episodes {[episodes[i] for i in empty if i < len(episodes)]}"
            else:
                where = f"batch rows {empty}"
            raise ValueError(
                f"Empty instruction ('task') at {where}: a language-conditioned policy needs a non-empty one. Give "
                "every episode its instruction (lerobot-edit-dataset --operation.type=modify_tasks), or train with "
                "--policy.use_language=false."
            )
        return complementary_data

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def make_discrete_pre_post_processors(
    config: DiscreteConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Builds Discrete Policy's preprocessor and postprocessor."""
    s = make_default_policy_processor_steps(config, dataset_stats)
    language_steps = []
    if config.use_language:
        language_steps = [
            RequireTaskProcessorStep(),
            TokenizerProcessorStep(
                tokenizer_name=config.text_encoder_name,
                max_length=config.tokenizer_max_length,
                padding="max_length",
                padding_side="right",
            ),
        ]
    return make_policy_processor_pipelines(
        input_steps=[s.rename_observations, s.add_batch_dim, *language_steps, s.to_device, s.normalize],
        output_steps=[s.unnormalize, s.to_cpu],
    )

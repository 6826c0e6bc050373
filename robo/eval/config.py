"""Schemas of the `eval` and `report` nodes (light: no torch or mujoco import)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from robo.config.schema import Invalid, Schema, param


@dataclass
class EvalConfig(Schema):
    episodes: int = param("episodes to run", min=1)
    seed: int = param("episode i runs on seed + i: disjoint from the recording seeds (checked)")
    workers: int = param("parallel worker processes, each with its own simulator and policy copy", min=1)
    videos: int = param("the first N episodes are saved as MP4 rollouts", min=0)
    n_action_steps: Optional[int] = param("actions executed per predicted chunk (receding horizon); "
                                          "null: the policy's")
    temporal_ensemble: Optional[float] = param("ACT temporal ensembling coefficient k (weights exp(-k*i)); "
                                               "null: off")
    num_inference_steps: Optional[int] = param("denoising (diffusion) or Euler (flow, vla) steps per chunk; "
                                               "null: the checkpoint's", min=1)
    guidance_scale: Optional[float] = param("vla's classifier-free guidance scale (policy.guidance_scale; a "
                                            "checkpoint trained with instruction_dropout); null: the checkpoint's",
                                            min=0.0)
    rtc: bool = param("real-time chunking without delay: each chunk continues the actions the previous one "
                      "left unexecuted (diffusion, flow, vla; with n_action_steps below the chunk)")
    instructions: str = param("the phrasings eval instructs with (env.instructions / heldout_instructions): "
                              "seen | heldout | both (alternating by episode)", choices=("seen", "heldout", "both"))
    ablations: list[str] = param("instruction ablations eval also runs, on the first ablation_episodes seeds: "
                                 "blank (no instruction) | swap (another task's instruction: a policy that "
                                 "reads it does the other task); tasks without instruction choices skip them")
    ablation_episodes: int = param("episodes per ablation", min=0)
    camera_codec: bool = param("pass each camera frame through the training dataset's video codec (its codec, "
                               "CRF and GOP from meta/info.json) before the policy sees it, as training "
                               "decoded them; false: raw renders")
    save_dataset: bool = param("also write every rollout (ablations included) as a LeRobot v3 dataset at "
                               "paths.rollouts, each episode's success, failure mode and instruction in its "
                               "metadata: inspect it in robo view, curate it with robo edit, merge it back")
    overlay_demos: int = param("expert demonstrations drawn in the obstacle overlay PNG", min=0)
    device: str = param("torch device of the policy")

    def check(self) -> None:
        bad = [a for a in self.ablations if a not in ("blank", "swap")]
        if bad:
            raise Invalid("ablations", f"{bad[0]!r} is not an ablation: blank | swap")
        super().check()


@dataclass
class ReportConfig(Schema):
    title: str = param("heading of the report")

"""Schema of the `deploy` node (light)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from robo.config.schema import Invalid, Schema, param


@dataclass
class DeployConfig(Schema):
    action: str = param("serve (a checkpoint) | run (drive the robot from a server) | bench (both, in "
                        "simulation, with injected latency)", choices=("serve", "run", "bench"))
    host: str = param("server address; anything but 127.0.0.1 needs deploy.token")
    port: int = param("server port (0: any free one)", min=0)
    token: Optional[str] = param("shared secret; clients send `Authorization: Api-Key <token>`")
    max_frame_mb: float = param("largest frame the server accepts", min=0.01)
    mode: str = param("async (request ahead, never wait) | sync (wait for each chunk: the baseline)",
                      choices=("async", "sync"))
    chunk_threshold: float = param("async: request when the queue holds <= this share of a chunk", min=0.0)
    similarity: float = param("skip an observation closer than this to the last one sent (max over state dims, "
                              "in the policy's normalised units), unless the queue is empty", min=0.0)
    aggregate: str = param("how overlapping chunks merge",
                           choices=("weighted_average", "latest_only", "average", "conservative"))
    rtc: bool = param("real-time chunking (flow, diffusion, vla): new chunks continue the queued actions")
    rtc_guidance: str = param("serve: estimate (pull each step's clean-chunk estimate towards the queue: the cost "
                              "of plain sampling) | gradient (Black et al.'s guidance through the U-Net's "
                              "Jacobian: ~4x slower on a CPU)", choices=("estimate", "gradient"))
    deadline_ms: float = param("a request without a reply after this is given up (and the connection re-made)",
                               min=1.0)
    instruction: Optional[str] = param("run / bench: the instruction sent with every observation (language "
                                       "policies read it); null: each episode's from env.instructions, as eval")
    episodes: int = param("run / bench: episodes driven (per mode and latency for bench)", min=1)
    seed: int = param("episode i uses seed + i: keep it beyond the recording seeds", min=0)
    extra_latency_ms: float = param("serve: delay added to every reply (latency experiments)", min=0.0)
    latencies_ms: list[float] = param("bench: the injected latencies to measure")
    modes: list[str] = param("bench: what to compare, of sync | async | async_rtc")
    episode_seconds: Optional[float] = param("bench / run: the task's time limit instead of env.episode_seconds "
                                             "(sync at high latency needs more); null: the env's")

    def check(self) -> None:
        bad = [m for m in self.modes if m not in ("sync", "async", "async_rtc")]
        if bad:
            raise Invalid("modes", f"{bad}: use sync, async, async_rtc")
        if not self.chunk_threshold <= 1.0:
            raise Invalid("chunk_threshold", "must be in [0, 1]")

"""Schema of the `deploy` node (light)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

from robo.config.schema import Invalid, Schema, param


@dataclass
class DeployConfig(Schema):
    action: str = param("serve (a checkpoint) | run (drive the robot from a server) | bench (both, in "
                        "simulation, with injected latency)", choices=("serve", "run", "bench"))
    host: str = param("server address; anything but loopback needs a token (deploy.token_env / token_file)")
    port: int = param("server port (0: any free one)", min=0)
    token_env: Optional[str] = param("the environment variable holding the shared secret (never a config value); "
                                     "clients send `Authorization: Api-Key <token>`; null: none")
    token_file: Optional[str] = param("or a file holding it, readable by its owner only (chmod 600); it wins over "
                                      "token_env")
    tls_cert_file: Optional[str] = param("serve: the TLS certificate (PEM, its chain after it): the server speaks "
                                         "wss://; with tls_key_file")
    tls_key_file: Optional[str] = param("serve: the certificate's private key (PEM)")
    tls_ca_file: Optional[str] = param("run: connect with wss://, trusting the certificates this CA bundle (PEM) "
                                       "signed; null: plain ws://")
    max_frame_mb: float = param("largest frame the server accepts", min=0.01)
    max_connections: int = param("serve: connections at once; the next is refused (HTTP 503) until one closes",
                                 min=1)
    workers: int = param("serve: inference processes, each with its own copy of the policy, so connections' "
                         "requests run at once on separate cores; 1: one inference thread in the server", min=1)
    max_instruction_chars: int = param("serve: the longest instruction (`task` / `prompt`) a request may carry; "
                                       "longer ones get an error frame", min=1)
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
        if (self.tls_cert_file is None) != (self.tls_key_file is None):
            raise Invalid("tls_cert_file", "give tls_cert_file and tls_key_file together")
        bad = [m for m in self.modes if m not in ("sync", "async", "async_rtc")]
        if bad:
            raise Invalid("modes", f"{bad}: use sync, async, async_rtc")
        if not self.chunk_threshold <= 1.0:
            raise Invalid("chunk_threshold", "must be in [0, 1]")

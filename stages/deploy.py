"""robo deploy serve paths.checkpoint=data/checkpoints/diffusion deploy.port=8000
robo deploy run deploy.host=127.0.0.1 deploy.port=8000 deploy.rtc=true
robo deploy bench                      # both in simulation, with injected latency

Asynchronous inference: `serve` puts a checkpoint behind a WebSocket (openpi's policy protocol,
msgpack frames); `run` drives the robot through the same robot interface as record and eval at
the task's rate, requesting the next chunk ahead of time so the arm never waits for the model
(robo/deploy/client.py, no torch); `bench` measures sync, async and async + real-time chunking
under injected latency and writes paths.deployment/metrics.json and a plot.
"""

from robo.deploy.config import DeployConfig
from robo.stage import Stage

stage = Stage(
    name="deploy",
    help="Serve a checkpoint (serve), drive the robot from it asynchronously (run), or measure both (bench).",
    params=["deploy", "env", "robot"],
    outputs=["deployment"],
    inputs=["checkpoint", "calibration"],
    config=DeployConfig,
    actions=("serve", "run", "bench"),
)


@stage.run
def run(cfg) -> dict:
    from robo.config import typed

    options = typed(cfg.deploy)
    if options.action == "serve":
        from robo.deploy.server import serve

        return serve(cfg.paths.checkpoint, options)
    if options.action == "run":
        from robo.deploy.run import run

        return run(typed(cfg.env), typed(cfg.robot), options, calibration_dir=cfg.paths.calibration)
    from robo.deploy.run import bench

    return bench(cfg.paths.checkpoint, typed(cfg.env), typed(cfg.robot), options,
                 calibration_dir=cfg.paths.calibration, out=cfg.paths.deployment)

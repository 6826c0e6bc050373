"""`robo train` end to end through the real CLI: checkpoint, DVC metrics/plot, MLflow run, resume."""

from __future__ import annotations

import json
import shutil

from robo_testing import ROOT, robo


def test_robo_train_cli_writes_checkpoint_metrics_and_mlflow_run(recorded, tmp_path):
    project = tmp_path / "project"
    shutil.copytree(ROOT / "conf", project / "conf")
    shutil.copytree(recorded, project / "data" / "dataset")
    small = ["policy=flow", "policy.down_dims=[16,32]", "policy.time_embed_dim=16", "policy.horizon=8",
             "policy.n_action_steps=4", "policy.cameras=[]", "train.batch_size=8", "train.log_every=5",
             "train.threads=1", "train.val_episodes=1", "train.val_every=5"]
    done = robo("train", *small, "train.steps=10", "train.stop_after=5", cwd=project)
    assert done.returncode == 0, done.stdout + done.stderr
    ckpt = project / "data" / "checkpoints" / "flow"
    assert json.loads((ckpt / "config.json").read_text())["step"] == 5
    done = robo("train", *small, "train.steps=10", "train.resume=true", cwd=project)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "final_loss" in done.stdout
    config = json.loads((ckpt / "config.json").read_text())
    assert config["step"] == 10 and config["policy"]["down_dims"] == [16, 32]
    metrics = json.loads((project / "reports" / "train" / "flow" / "metrics.json").read_text())
    assert metrics["step"] == 10 and metrics["samples_per_s"] > 0 and 0 <= metrics["data_wait_share"] <= 1
    curve = (project / "reports" / "train" / "flow" / "loss.tsv").read_text().splitlines()
    # one episode of four held out: validated at the stop (step 5) and at the end, across the resume
    assert curve[0] == "step\tloss\tlr\tval_loss" and curve[-1].startswith("10\t")
    assert [r.split("\t")[0] for r in curve[1:] if r.split("\t")[3]] == ["5", "10"]
    assert metrics["final_val_loss"] > 0 and metrics["best_val_step"] in (5, 10)

    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{project / '.robo' / 'mlflow.db'}")
    runs = mlflow.search_runs(experiment_names=["robo"], output_format="list")
    last = max(runs, key=lambda r: r.info.start_time)
    assert last.info.status == "FINISHED"
    client = mlflow.MlflowClient()
    assert [m.step for m in client.get_metric_history(last.info.run_id, "loss")] == [10]
    assert [m.step for m in client.get_metric_history(last.info.run_id, "val_loss")] == [10]
    assert last.data.params["dataset_frames"] == str(3 * 30) and last.data.params["val_frames"] == "30"
    assert client.get_metric_history(last.info.run_id, "lr")
    assert last.data.params["policy.name"] == "flow"
    names = {a.path for a in client.list_artifacts(last.info.run_id, "checkpoint")}
    assert "checkpoint/model.safetensors" in names


def test_robo_train_missing_stats_is_one_line_error(recorded, tmp_path):
    project = tmp_path / "project"
    shutil.copytree(ROOT / "conf", project / "conf")
    shutil.copytree(recorded, project / "data" / "dataset")
    (project / "data" / "dataset" / "meta" / "stats.json").unlink()
    done = robo("train", "policy=bc", "train.steps=2", "tracking.enabled=false", cwd=project)
    assert done.returncode != 0
    assert "robo stats" in done.stderr + done.stdout and "Traceback" not in done.stderr


def test_robo_train_streams_at_the_policys_resolution_and_the_policy_scales_live_frames(recorded, tmp_path):
    import numpy as np
    import torch

    from robo.policy.base import resize_images
    from robo.train.checkpoint import load_policy

    project = tmp_path / "project"
    shutil.copytree(ROOT / "conf", project / "conf")
    shutil.copytree(recorded, project / "data" / "dataset")
    done = robo("train", "policy=bc", "policy.vision.channels=[8,16]", "policy.vision.resize=[16,16]",
                "train.loader.mode=stream", "train.loader.segment_frames=8", "train.steps=6", "train.batch_size=8",
                "train.threads=1", cwd=project)
    assert done.returncode == 0, done.stdout + done.stderr
    import mlflow

    mlflow.set_tracking_uri(f"sqlite:///{project / '.robo' / 'mlflow.db'}")
    run = mlflow.search_runs(experiment_names=["robo"], output_format="list")[0]
    assert run.data.params["loader_mode"] == "stream" and run.data.params["train.loader.mode"] == "stream"
    policy = load_policy(project / "data" / "checkpoints" / "bc")
    assert policy.image_encoder.map_shape[1:] == (2, 2)  # built for 16x16 inputs (stem 4x, one stride-2 stage)
    frame = np.random.default_rng(0).integers(0, 256, (1, 32, 32, 3), dtype=np.uint8)  # the camera's own size
    obs = {"observation.state": torch.zeros(1, 4), "observation.images.top": frame}
    small = resize_images(torch.from_numpy(frame).permute(0, 3, 1, 2).float() / 255, (16, 16))
    full = policy.predict_action_chunk(obs)
    policy.reset()
    assert torch.allclose(full, policy.predict_action_chunk({**obs, "observation.images.top": small}), atol=1e-6)


def test_a_policys_steps_factor_scales_train_steps_and_zero_is_an_error(recorded, tmp_path):
    """policy.steps_factor gives one policy of a pipeline a longer budget (the language preset's vla:
    2 x train.steps); train.steps still scales it."""
    project = tmp_path / "project"
    shutil.copytree(ROOT / "conf", project / "conf")
    shutil.copytree(recorded, project / "data" / "dataset")
    small = ["policy=bc", "policy.cameras=[]", "train.batch_size=4", "train.log_every=1", "train.threads=1",
             "tracking.enabled=false", "train.steps=3"]
    done = robo("train", *small, "policy.steps_factor=2", cwd=project)
    assert done.returncode == 0, done.stdout + done.stderr
    ckpt = project / "data" / "checkpoints" / "bc"
    assert json.loads((ckpt / "config.json").read_text())["step"] == 6
    curve = (project / "reports" / "train" / "bc" / "loss.tsv").read_text().splitlines()
    assert curve[-1].startswith("6\t")
    done = robo("train", *small, "policy.steps_factor=0", cwd=project)
    assert done.returncode != 0 and "Traceback" not in done.stderr
    assert "steps_factor" in (done.stderr + done.stdout).strip().splitlines()[-1]

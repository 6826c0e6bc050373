"""`robo train train.strategy=ddp train.devices=2` on CPU (gloo): two real processes through the CLI."""

from __future__ import annotations

import shutil

from robo_testing import ROOT, robo
from safetensors.torch import load_file

BASE = ["policy=bc", "policy.cameras=[]", "policy.hidden_dims=[64,64]", "policy.dropout=0.0", "train.steps=8",
        "train.warmup_steps=1", "train.log_every=2", "train.save_every=4", "train.seed=3", "train.threads=1",
        "train.accelerator=cpu"]
DDP = ["train.strategy=ddp", "train.devices=2"]


def project(tmp_path, recorded, name):
    root = tmp_path / name
    shutil.copytree(ROOT / "conf", root / "conf")
    shutil.copytree(recorded, root / "data" / "dataset")
    return root


def curve(root):
    rows = (root / "reports" / "train" / "bc" / "loss.tsv").read_text().splitlines()[1:]
    return [(int(r.split("\t")[0]), float(r.split("\t")[1])) for r in rows]


def test_two_processes_with_batch_b_train_as_one_with_batch_2b_and_rank_0_alone_writes(recorded, tmp_path):
    import mlflow

    two = project(tmp_path, recorded, "two")
    done = robo("train", *BASE, *DDP, "train.batch_size=4", cwd=two)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    one = project(tmp_path, recorded, "one")
    done = robo("train", *BASE, "train.batch_size=8", cwd=one)
    assert done.returncode == 0, done.stderr[-3000:]
    # the ranks' halves of each step are the one process's batch; gradients are averaged
    a, b = (load_file(str(r / "data" / "checkpoints" / "bc" / "model.safetensors")) for r in (two, one))
    assert max((a[k] - b[k]).abs().max().item() for k in a) < 1e-4
    (steps_a, loss_a), (steps_b, loss_b) = zip(*curve(two), strict=True), zip(*curve(one), strict=True)
    assert steps_a == steps_b == (2, 4, 6, 8)
    assert all(abs(x - y) <= 1e-4 * max(1.0, abs(y)) for x, y in zip(loss_a, loss_b, strict=True))
    # one checkpoint and one MLflow run: rank 0's
    assert not list((two / "data" / "checkpoints").glob("bc?*"))
    mlflow.set_tracking_uri(f"sqlite:///{two / '.robo' / 'mlflow.db'}")
    runs = mlflow.search_runs(experiment_names=["robo"], output_format="list")
    assert len(runs) == 1 and runs[0].data.params["train.devices"] == "2"


def test_resuming_on_another_world_size_warns_that_the_order_changes(recorded, tmp_path):
    root = project(tmp_path, recorded, "resume")
    done = robo("train", *BASE, *DDP, "train.batch_size=4", "train.stop_after=4", "tracking.enabled=false", cwd=root)
    assert done.returncode == 0, done.stderr[-3000:]
    done = robo("train", *BASE, "train.batch_size=4", "train.resume=true", "tracking.enabled=false", cwd=root)
    assert done.returncode == 0, done.stderr[-3000:]
    assert "saved by 2 training process(es), resumed on 1" in done.stderr.replace("\n", " ")

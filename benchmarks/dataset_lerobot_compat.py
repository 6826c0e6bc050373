"""Cross-check with LeRobot 0.4.x: robo-written datasets load in LeRobot with the same values,
and LeRobot-written datasets load (and validate) in robo with the same values.

Run from a throwaway venv where `lerobot` is importable (never robo's own venv), e.g.
    PYTHONPATH=/work/main /tmp/lrvenv/bin/python benchmarks/dataset_lerobot_compat.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

FPS = 30
CAMS = ("observation.images.top", "observation.images.wrist")
WINDOWS = {"observation.state": [-1 / FPS, 0.0], "action": [k / FPS for k in range(4)],
           CAMS[0]: [-1 / FPS, 0.0]}


def compare(robo_ds, lr_ds, label: str, cams: tuple[str, ...] = CAMS) -> None:
    """Every sample's tensors equal (images exactly: both decode the same file with PyAV)."""
    assert len(robo_ds) == len(lr_ds), (len(robo_ds), len(lr_ds))
    worst = 0.0
    for i in range(len(robo_ds)):
        a, b = robo_ds[i], lr_ds[i]
        for key in ("observation.state", "action", *cams, "observation.state_is_pad", "action_is_pad",
                    f"{CAMS[0]}_is_pad"):
            x, y = torch.as_tensor(a[key]), torch.as_tensor(b[key])
            assert x.shape == y.shape, (key, x.shape, y.shape)
            worst = max(worst, float((x.float() - y.float()).abs().max()))
        for key in ("index", "episode_index", "frame_index", "task_index"):
            assert int(a[key]) == int(b[key]), (i, key)
        assert abs(float(a["timestamp"]) - float(b["timestamp"])) < 1e-6
        assert a["task"] == b["task"]
    print(f"{label}: {len(robo_ds)} samples, max |robo - lerobot| = {worst:.3g}")
    assert worst < 1e-6


def main() -> None:
    from lerobot.datasets.lerobot_dataset import LeRobotDataset as LeRobot

    from robo.dataset.loader import WindowedDataset
    from robo.dataset.synthetic import features, frame, make_dataset
    from robo.dataset.validate import validate_dataset

    tmp = Path(tempfile.mkdtemp(prefix="robo-compat-"))
    # 1. robo writes, LeRobot reads.
    root = make_dataset(tmp / "robo", episodes=3, frames=[20, 15, 25], size=32, tasks=("reach", "push"))
    lr = LeRobot("local/robo", root=root, delta_timestamps=WINDOWS, video_backend="pyav")
    compare(WindowedDataset(root, WINDOWS, cache_dir=tmp / "cache"), lr, "robo -> lerobot")
    for key in ("action", "observation.state"):
        np.testing.assert_allclose(np.asarray(lr.meta.stats[key]["mean"]),
                                   np.asarray(WindowedDataset(root).meta.stats[key]["mean"]), rtol=1e-6)
    # 2. LeRobot writes, robo reads and validates.
    feats = {k: {**v, "shape": tuple(v["shape"])} for k, v in features(("top", "wrist"), 32, 6).items()}
    out = LeRobot.create("local/lerobot", fps=FPS, features=feats, root=tmp / "lerobot", robot_type="t",
                         use_videos=True)
    rng = np.random.default_rng(0)
    for ep, n in enumerate((18, 12)):
        for i in range(n):
            out.add_frame({**frame(ep, i, rng, ("top", "wrist"), 32, 6), "task": f"task {ep}"})
        out.save_episode()
    out.finalize()
    report = validate_dataset(tmp / "lerobot")
    print(f"robo validate on a LeRobot-written dataset: ok={report['ok']} errors={report['errors'][:3]} "
          f"warnings={[w['message'] for w in report['warnings']][:3]}")
    lr2 = LeRobot("local/lerobot", root=tmp / "lerobot", delta_timestamps=WINDOWS, video_backend="pyav")
    compare(WindowedDataset(tmp / "lerobot", WINDOWS, cache_dir=tmp / "cache"), lr2, "lerobot -> robo")
    # 3. robo edit's outputs load in LeRobot: episodes deleted from each, the two robo-written
    # datasets merged, a LeRobot-written dataset cut, a camera renamed.
    import robo.edit
    from robo.edit import edit
    from robo.edit.config import EditConfig

    robo.edit._fingerprint = lambda root: None  # LeRobot's venv has no DVC to hash the inputs with

    def edited(name: str, inputs: list[Path], **ops) -> Path:
        base = dict(keep=None, delete=None, split=None, seed=0, remove_features=[], rename_features={},
                    overwrite=False)
        figures = edit(EditConfig(inputs=[str(p) for p in inputs], **{**base, **ops}), output=tmp / name)
        print(f"robo edit {name}: {figures}")
        return tmp / name

    for name, inputs, ops in (("cut", [root], {"delete": {"episodes": [1]}}),
                              ("merged", [root, root], {"delete": {"episodes": [0]}}),
                              ("lerobot-cut", [tmp / "lerobot"], {"delete": {"episodes": [0]}}),
                              ("renamed", [root], {"rename_features": {CAMS[1]: "observation.images.side"}})):
        path = edited(name, inputs, **ops)
        windows = {k if k != CAMS[1] else "observation.images.side": v for k, v in WINDOWS.items()}
        assert validate_dataset(path)["ok"], validate_dataset(path)["errors"][:3]
        lr3 = LeRobot(f"local/{name}", root=path, delta_timestamps=windows, video_backend="pyav")
        cams = (CAMS[0], "observation.images.side") if name == "renamed" else CAMS
        compare(WindowedDataset(path, windows, cache_dir=tmp / f"cache-{name}"), lr3, f"robo edit {name} -> lerobot",
                cams=cams)
    print(f"ok ({tmp})")


if __name__ == "__main__":
    main()

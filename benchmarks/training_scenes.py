"""A checkpoint on the scenes it was trained on and on new ones: the generalisation gap.

    .venv/bin/python benchmarks/training_scenes.py --params pipelines/pick_place/params.yaml \
        --checkpoint runs/seeds/checkpoints/diffusion_s0 --episodes 30 --out runs/scenes/diffusion_s0 [key=value ...]

`robo eval` refuses the recording seeds; this replays the first N recorded episodes' scenes (their
seeds, from the dataset's per-episode metadata) and then N new ones (eval.seed onward), with the
same checkpoint and eval settings (the preset's, e.g. the camera codec), and prints both success
rates. Trailing key=value words are Hydra overrides. Results: <out>/training, <out>/new.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", type=Path, required=True)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--out", type=Path, required=True)
    args, overrides = ap.parse_known_args()
    from robo.cli import load_config
    from robo.config import typed
    from robo.dataset.reader import DatasetMeta
    from robo.eval.evaluate import evaluate
    from robo.eval.metrics import wilson_interval

    cfg = load_config([*overrides, f"eval.episodes={args.episodes}", "eval.videos=0", "eval.ablations=[]"],
                      args.params)
    dataset = Path(cfg.paths.dataset)
    meta = DatasetMeta(dataset)
    seeds = [meta.episode_metadata(ep).get("seed") for ep in range(min(args.episodes, meta.total_episodes))]
    if None in seeds:
        sys.exit(f"{dataset}: episodes without a recorded seed (not recorded by robo record)")
    common = dict(dataset=dataset, calibration_dir=cfg.paths.calibration)
    for name, chosen in (("training", seeds), ("new", None)):
        m = evaluate(args.checkpoint, typed(cfg.env), typed(cfg.robot), typed(cfg.eval), out=args.out / name,
                     seeds=chosen, **common)
        wins = round(m["success_rate"] * m["episodes"])
        lo, hi = wilson_interval(wins, m["episodes"])
        print(f"{name} scenes: success {100 * m['success_rate']:.0f}% ({wins}/{m['episodes']}, "
              f"95% {100 * lo:.0f}–{100 * hi:.0f}%), failures {m.get('failure_modes', {})}")


if __name__ == "__main__":
    main()

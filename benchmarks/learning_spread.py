"""How far each learning test's figure sits from its threshold, over training seeds, thread counts and
torch's CPU kernel paths: the figures the policy tests assert on, computed by the tests' own functions.

    python benchmarks/learning_spread.py --seeds 0 1 2 3 4 --threads 1 --json runs/spread-1-avx2.json
    ATEN_CPU_CAPABILITY=default python benchmarks/learning_spread.py --threads 2 ...   (portable kernels)
    python benchmarks/learning_spread.py --only bimodal/flow camera/act

Prints one row per figure: min, mean and max over the seeds, then each seed's value. Float results
differ between CPUs (ISA, reduction order), so a test asserts where the whole spread clears its bound.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT / "tests"), str(ROOT / "tests" / "policy")]


def figures(scratch: Path) -> dict:
    """figure name -> f(seed) -> {quantity: value}."""
    import test_entities as ent
    import test_film as film
    import test_guidance as guide
    import test_learning as learn
    import test_vision as vis
    import test_vla as vla

    from robo.dataset.synthetic import make_dataset

    recorded = {}

    def dataset():
        if not recorded:
            recorded["ds"] = make_dataset(scratch / "ds", episodes=6, frames=40, cameras=("top",), dim=4,
                                          action_dim=2, codec="h264", motion="bimodal")
        return recorded["ds"]

    out = {f"bimodal/{n}": (lambda s, n=n: learn.bimodal(n, s)) for n in ("bc", "diffusion", "flow")}
    out |= {f"loss/{n}": (lambda s, n=n: {"ratio": learn.loss_ratio(n, dataset(), scratch / f"{n}-{s}", s)})
            for n in learn.NAMES}
    out |= {"left_right/vla": lambda s: {"follows": vla._train("vla", seed=s)},
            "left_right/flow": lambda s: {"follows": vla._train("flow", seed=s)},
            "left_right/flow_task_words": lambda s: {"follows": vla._train("flow", seed=s,
                                                                           task_words=["left", "right"])},
            "three/vla": lambda s: {"nearest": vla.nearest_named("vla", s)},
            "three/flow": lambda s: {"nearest": vla.nearest_named("flow", s)},
            "guidance": guide.guidance}
    out |= {f"film/{n}": (lambda s, n=n: film.film_errors(n, s)) for n in film.FILM_VALUES}
    out |= {"entities/250": lambda s: {"nearest": ent.nearest_told(250, s)},
            "entities/60_plain": lambda s: {"nearest": ent.nearest_told(60, s)},
            "entities/60_grounded": lambda s: {"nearest": ent.nearest_told(60, s, entity_grounding=True)},
            "entities/100_no_tokens": lambda s: {"nearest": ent.nearest_told(100, s, entity_grounding=True,
                                                                             instruction_tokens=False)},
            "pads/mean": lambda s: dict(zip(("seen", "heldout"), ent.nearest_pad_told(60, s), strict=True)),
            "pads/contrast": lambda s: dict(zip(("seen", "heldout"),
                                                ent.nearest_pad_told(60, s, grounding_contrast=True), strict=True))}
    out |= {f"camera/{n}": (lambda s, n=n: vis.camera(n, s)) for n in ("bc", "act", "diffusion", "flow")}
    return out


# what each test asserts on the figure (the tests hold the assertions; this is their summary)
BOUNDS = {
    "bimodal/bc": "max_abs < 0.2 (seed 0)",
    "bimodal/diffusion": "0.3 <= positive <= 0.7, near_mode > 0.75, off_mode < 0.25 (seed 0)",
    "bimodal/flow": "the same on the mean of seeds 0-2",
    "loss/": "ratio < 0.6 (seed 0)",
    "left_right/vla": "follows >= 0.95 (seed 0)",
    "left_right/flow": "follows <= 0.7 (seed 0)",
    "left_right/flow_task_words": "follows >= 0.95 (seed 0)",
    "three/vla": "nearest >= 0.8 (seed 0)",
    "three/flow": "nearest <= 0.55 (seed 0)",
    "guidance": "means of seeds 0-2: guided_toward >= 2 x plain_toward > 0, guided >= 0.95, guided > plain",
    "film/": "err < 0.2 and other > 2 x err (seed 0)",
    "entities/250": "nearest >= 0.8 (seed 0)",
    "entities/60_": "means of seeds 0-4: grounded >= 0.45 and >= plain + 0.1",
    "entities/100_no_tokens": "nearest >= 0.7 (seed 0)",
    "pads/": "means of seeds 0-2: min(contrast) >= 0.8 and >= max(mean) + 0.2",
    "camera/": "err < 0.2, blind_err > 0.35 and > 2 x err, moved > 0.2 (seed 0)",
}


def bound(name: str) -> str:
    return next((text for key, text in BOUNDS.items() if name == key or (key.endswith(("/", "_"))
                                                                         and name.startswith(key))), "")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--threads", type=int, default=1, help="torch.set_num_threads (the policy tests run at 1)")
    ap.add_argument("--only", nargs="*", default=None, help="figure names or their prefixes")
    ap.add_argument("--json", type=Path, default=None, help="write every value here")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    kernels = torch.backends.cpu.get_cpu_capability()
    print(f"threads {args.threads}, kernels {kernels} (ATEN_CPU_CAPABILITY="
          f"{os.environ.get('ATEN_CPU_CAPABILITY', 'unset')}), seeds {args.seeds}", flush=True)
    results: dict[str, dict[str, list[float]]] = {}
    with tempfile.TemporaryDirectory() as scratch:
        for name, fn in figures(Path(scratch)).items():
            if args.only and not any(name == o or name.startswith(o.rstrip("/") + "/") for o in args.only):
                continue
            start = time.perf_counter()
            runs = [fn(seed) for seed in args.seeds]
            took = (time.perf_counter() - start) / len(runs)
            results[name] = {k: [float(r[k]) for r in runs] for k in runs[0]}
            for k, values in results[name].items():
                print(f"{name:28s} {k:10s} min {min(values):.3f}  mean {statistics.mean(values):.3f}  max "
                      f"{max(values):.3f}   [{' '.join(f'{v:.3f}' for v in values)}]   {took:.1f} s/seed",
                      flush=True)
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"threads": args.threads, "kernels": kernels, "seeds": args.seeds,
                                         "figures": results, "bounds": {n: bound(n) for n in results}},
                                        indent=1) + "\n")


if __name__ == "__main__":
    main()

"""robo stats stats.image_samples_per_episode=20

Recomputes meta/stats.json (min, max, mean, std, count, q01/q10/q50/q90/q99; images per
channel on pixels/255 from sampled frames) and the per-episode stats, streaming with bounded
memory, from paths.annotated_dataset into the final version paths.dataset (training reads it).
"""

from robo.dataset.config import StatsConfig
from robo.stage import Stage

stage = Stage(
    name="stats",
    help="Recompute dataset statistics into the final dataset version (paths.dataset).",
    params=["stats"],
    outputs=["dataset"],
    inputs=["annotated_dataset"],
    config=StatsConfig,
)


@stage.run
def run(cfg) -> dict:
    from robo import tracking
    from robo.dataset import layout
    from robo.dataset.stats import stats

    s = cfg.stats
    summary = stats(cfg.paths.annotated_dataset, cfg.paths.dataset,
                    image_samples_per_episode=s.image_samples_per_episode, bins=s.bins, compact=s.compact)
    tracking.log_artifact(f"{cfg.paths.dataset}/{layout.STATS}")
    return summary

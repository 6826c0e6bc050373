"""robo import import.source=data/aloha_sim_transfer_cube paths.raw_dataset=data/raw

Imports outside data into a LeRobot v3.0 dataset at paths.raw_dataset, where `robo record` would
have written it, so validate, annotate, stats and train follow unchanged. import.layout (auto:
detected) is a LeRobot v2.1 folder, an ACT/ALOHA HDF5 file or folder of episode_*.hdf5, or a
robomimic HDF5 file. The dataset is built beside paths.raw_dataset and swapped in whole: a failed
import leaves nothing there (an existing dataset, with import.overwrite=true, stays as it was).
The config node is cfg["import"]: `import` is a Python keyword.
"""

from robo.dataset.config import ImportConfig
from robo.stage import Stage

stage = Stage(
    name="import",
    help=("Import a LeRobot v2.1 folder, an ALOHA HDF5 or a robomimic HDF5 (import.source=...) into a "
          "LeRobot v3.0 dataset at paths.raw_dataset."),
    params=["import"],
    outputs=["raw_dataset"],
    inputs=[],
    config=ImportConfig,
)


@stage.run
def run(cfg) -> dict:
    from robo.config import typed
    from robo.dataset.importers import import_dataset

    return import_dataset(typed(cfg["import"]), dataset=cfg.paths.raw_dataset)

"""LeRobotDataset v3.0: writer, reader, fast windowed training loader, checks and statistics.

- `writer.DatasetWriter`: streaming, crash-safe writer (background video encoding, atomic commits).
- `reader.LeRobotDataset` / `reader.DatasetMeta`: metadata, frames by global index, episodes.
- `loader.WindowedDataset`: torch Dataset with LeRobot `delta_timestamps` semantics over a
  decoded-once uint8 frame cache.
- `record`, `validate`, `annotate`, `stats`: the library behind `robo record|validate|annotate|stats`
  (`statistics`: the stats themselves; `compact`: merging a recording's small files).
Heavy modules (pyarrow, av, torch) are imported by the submodules only.
"""

"""LeRobotDataset v3.0: writer, reader, fast windowed training loader, checks and statistics.

- `writer.DatasetWriter`: streaming, crash-safe writer (background video encoding, atomic commits).
- `reader.LeRobotDataset` / `reader.DatasetMeta`: metadata, frames by global index, episodes.
- `loader.WindowedDataset`: torch Dataset with LeRobot `delta_timestamps` semantics over a
  decoded-once uint8 frame cache.
- `validate`, `annotate`, `compute_stats`: the library behind `robo validate|annotate|stats`.
Heavy modules (pyarrow, av, torch) are imported by the submodules only.
"""

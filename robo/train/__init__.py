"""Training (`trainer.train`, the library behind `robo train`) and checkpoint folders
(safetensors + JSON, no pickle). Importing this package stays light: torch loads with `trainer`."""

"""Training on the Lightning Trainer, and checkpoint folders (safetensors + JSON, no pickle)."""

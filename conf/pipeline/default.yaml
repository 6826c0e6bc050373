# The policies dvc.yaml trains, evaluates and compares (train@<p>, eval@<p>, the report's rows).
policies: [bc, act, diffusion, flow, vla]

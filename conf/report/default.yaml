# robo report: which evaluated policies to compare, in table order. dvc.yaml trains and
# evaluates exactly these (each from its preset under `policies`).
policies: [bc, act, diffusion, flow]

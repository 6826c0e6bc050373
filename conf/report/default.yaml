# robo report: which evaluated policies to compare, in table order.
policies: [bc, act, diffusion, flow]

# Meta-World v3 (metaworld 3.1.1 on MuJoCo 3.3.0): run in .venv-metaworld (bash scripts/setup.sh metaworld)
# with robot=direct. One task here; tasks: [the ten of MT10] makes each episode draw one of them.
name: metaworld
task: open the drawer
instructions:                    # {goal}: the episode's goal phrase (robo/env/metaworld/__init__.py)
  - "{goal}"
  - "please {goal}"
  - "your task: {goal}"
heldout_instructions:            # eval only
  - "now {goal}"
  - "{goal}, please"
heldout_families: {}             # more held-out phrasings by family, each reported on its own
fps: 80                          # Meta-World's own rate: frame_skip 5 x 2.5 ms
physics_substeps: 5
episode_seconds: 6.25            # Meta-World's 500 steps; success ends an episode sooner
cameras: []                      # e.g. [corner]: rendered at image_size (software EGL on CPU: slow)
image_size: 96
tasks: [drawer-open-v3]
goals: benchmark                 # benchmark: the 50 train goals of metaworld.MT1/MT10 | fresh: new per seed
benchmark_seed: 0

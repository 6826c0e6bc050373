# robo's SLURM preset for `robo <stage> -m ...` (hydra-submitit-launcher: pip install -e '.[slurm]').
# One sweep is one SLURM array job; each of its jobs runs `robo <stage> <its overrides>` as its
# own process, from the same project folder and Python, so both must be on storage the nodes share.
#   robo train -m train.seed=0,1,2 hydra/launcher=slurm hydra.launcher.partition=gpu
# Any key below is overridable in the same way, e.g. hydra.launcher.timeout_min=240. Not part of
# params.yaml: `hydra` is Hydra's own node. The plugin's submitit_slurm lists every key it knows.
defaults:
  - submitit_slurm
  - _self_

# sbatch scripts, pickles and submitit's logs (<job id>_0_log.out/.err) of each job, inside the
# sweep's folder .robo/sweeps/<id>/ beside robo's own job-NNNN.log and job-NNNN.json
submitit_folder: ${hydra.sweep.dir}/.submitit/%j
partition: null         # --partition; null: the cluster's default partition
account: null           # --account, where the cluster bills jobs to an account
qos: null               # --qos
timeout_min: 240        # --time, per job, in minutes: SLURM kills the job after it
nodes: 1                # robo's stages run on one machine
tasks_per_node: 1       # keep 1: every task would run the whole job again
gpus_per_node: 1        # --gpus-per-node; null for stages that need none (calibrate, report, ...)
cpus_per_task: 8        # --cpus-per-task: data loading, MuJoCo, torch threads
mem_gb: 32              # --mem, per node
array_parallelism: 64   # jobs of one sweep running at once
setup: null             # shell lines run before the job, e.g. [module load cuda/12.4]
additional_parameters: {}  # any other sbatch option, e.g. {constraint: a100, mail-type: END}

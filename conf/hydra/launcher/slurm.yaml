# SLURM through submitit (pip install 'sensorbot[slurm]'): each sweep job becomes a SLURM job; the MLflow
# parent/child structure is the same as with the basic and joblib launchers. Needs a tracking store that all
# nodes reach (tracking.uri=http://<mlflow server>) and a shared file system for the sweep folder.
#   sensorbot -m hydra/launcher=slurm hydra.launcher.partition=<partition> classifier=lda,svm,mlp
defaults:
  - submitit_slurm

timeout_min: 60
cpus_per_task: 2
mem_gb: 8
nodes: 1
tasks_per_node: 1
partition: null
array_parallelism: 64

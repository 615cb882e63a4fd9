#!/usr/bin/env bash
# One sweep on a SLURM allocation: a Ray head on the first node, a Ray worker on every other node,
# then the same `recipe sweep run` as on a laptop, joined to that cluster. Resubmitting the same
# script resumes: the results store says what is done.
#   sbatch jobs/slurm.sh sweeps/figure_main.yaml /shared/results/figure_main
#SBATCH --job-name=marl-recipe
#SBATCH --nodes=4
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task=16
#SBATCH --time=24:00:00
#SBATCH --output=slurm-%j.out
# For GPUs add e.g. `#SBATCH --gpus-per-node=4` (Ray sees them through CUDA_VISIBLE_DEVICES).
set -euo pipefail
SPEC=${1:?usage: sbatch jobs/slurm.sh SPEC.yaml RESULTS_DIR}
RESULTS=${2:?usage: sbatch jobs/slurm.sh SPEC.yaml RESULTS_DIR (on a filesystem the first node sees)}
PORT=${RAY_PORT:-6379}

mapfile -t NODES < <(scontrol show hostnames "$SLURM_JOB_NODELIST")
HEAD=${NODES[0]}
HEAD_IP=$(srun --nodes=1 --ntasks=1 -w "$HEAD" hostname --ip-address | awk '{print $1}')
CPUS=${SLURM_CPUS_PER_TASK:-1}

# Ray's dashboard stays on the head's localhost; --block keeps each srun step alive with its node.
srun --nodes=1 --ntasks=1 -w "$HEAD" \
    ray start --head --node-ip-address="$HEAD_IP" --port="$PORT" --num-cpus="$CPUS" \
    --dashboard-host=127.0.0.1 --disable-usage-stats --block &
sleep 10
for node in "${NODES[@]:1}"; do
    srun --nodes=1 --ntasks=1 -w "$node" \
        ray start --address="$HEAD_IP:$PORT" --num-cpus="$CPUS" --disable-usage-stats --block &
done
sleep 10

# The driver runs here (the batch step, on the head node); a crash or a time limit loses only the
# runs in flight.
recipe sweep run "$SPEC" --results "$RESULTS" --address "$HEAD_IP:$PORT" --no-progress

# A Ray cluster on machines you already have (Ray's "local" provider: SSH to fixed hosts).
#   ray up jobs/cluster.yaml                 # install marl-recipe everywhere, start the head and workers
#   ray job submit --address http://127.0.0.1:8265 --working-dir . -- \
#       recipe sweep run sweeps/figure_main.yaml --results /shared/results/figure_main
#   (`ray dashboard jobs/cluster.yaml` forwards the head's dashboard port to this machine first)
#   ray down jobs/cluster.yaml
# Edit the hosts, the user and the key; everything else works as it is. On a cloud, start from
# Ray's own examples (ray/autoscaler/aws/example-full.yaml) and keep the setup and start commands.
cluster_name: marl-recipe
provider:
  type: local
  head_ip: 10.0.0.1
  worker_ips: [10.0.0.2, 10.0.0.3]
auth:
  ssh_user: researcher
  ssh_private_key: ~/.ssh/id_ed25519
upscaling_speed: 1.0
idle_timeout_minutes: 5
file_mounts: {}
setup_commands:
  # CPU torch wheel first; on GPU nodes use `pip install torch` (a CUDA build) instead.
  - test -d ~/marl-recipe || git clone YOUR-MARL-RECIPE-REPO-URL ~/marl-recipe  # edit: your clone of this repo
  - cd ~/marl-recipe && git pull --ff-only && python3 -m venv .venv && . .venv/bin/activate
    && pip install torch==2.13.0 && pip install -e '.[cluster]'
  - grep -q marl-recipe/.venv ~/.bashrc || echo '. ~/marl-recipe/.venv/bin/activate' >> ~/.bashrc
head_setup_commands: []
worker_setup_commands: []
# The dashboard (and with it job submission) listens on the head's localhost only: reach it
# through `ray dashboard` (an SSH tunnel), never an open port.
head_start_ray_commands:
  - ray stop
  - ray start --head --port=6379 --dashboard-host=127.0.0.1 --autoscaling-config=~/ray_bootstrap_config.yaml
worker_start_ray_commands:
  - ray stop
  - ray start --address=$RAY_HEAD_IP:6379

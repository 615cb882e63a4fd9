"""The cluster files under jobs/: the Ray cluster YAML passes Ray's own schema (and a typo in it
would not), the SLURM script is valid bash that ends in the same `recipe sweep run`."""

import subprocess
from pathlib import Path

import pytest
import yaml
from ray.autoscaler._private.util import prepare_config, validate_config

JOBS = Path(__file__).resolve().parents[1] / "jobs"


def test_cluster_yaml_passes_rays_schema():
    config = yaml.safe_load((JOBS / "cluster.yaml").read_text())
    validate_config(prepare_config(config))
    assert "--dashboard-host=127.0.0.1" in " ".join(config["head_start_ray_commands"])  # dashboard on localhost only
    config["head_start_ray_comands"] = config.pop("head_start_ray_commands")
    with pytest.raises(Exception, match="head_start_ray_comands"):
        validate_config(prepare_config(config))


def test_slurm_script_is_valid_bash_and_runs_the_sweep_on_the_allocation():
    script = JOBS / "slurm.sh"
    subprocess.run(["bash", "-n", str(script)], check=True)
    text = script.read_text()
    assert "#SBATCH --nodes=" in text and 'recipe sweep run "$SPEC" --results "$RESULTS" --address "$HEAD_IP:$PORT"' in text

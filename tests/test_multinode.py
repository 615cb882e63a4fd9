"""Several nodes, simulated with ray.cluster_utils.Cluster on this machine: a head that runs no
task and two worker nodes of different sizes. A worker node removed mid-study loses the packs it
ran; Ray runs them again on the other node, and every run is committed once (issue 26)."""

import threading
import time

import pytest

from jobs.driver import run_grid
from jobs.store import ResultsStore
from sweeps.spec import SweepSpec, expand

pytestmark = pytest.mark.slow


@pytest.fixture
def cluster():
    import ray
    from ray.cluster_utils import Cluster

    c = Cluster(initialize_head=True, head_node_args={"num_cpus": 0})  # the driver's node: no tasks there
    small = c.add_node(num_cpus=1)
    c.add_node(num_cpus=2)
    c.wait_for_nodes()
    ray.init(address=c.address, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield c, small
    ray.shutdown()
    c.shutdown()


def test_a_worker_node_removed_mid_study_loses_only_in_flight_packs_and_every_run_is_committed_once(tmp_path, cluster):
    from jobs.ray_executor import RayPool

    c, small = cluster
    fixed = {"task": "two_step_game", "num_updates": 1500, "log_every": 500, "eval_every": 1500, "hidden_dim": 16}
    configs = expand(SweepSpec(name="nodes", fixed=fixed, seeds=9, pack=1))
    store = ResultsStore(tmp_path / "store")
    pool = RayPool(store.running_dir, address=c.address, cpus=1, retries=3)

    def remove_when_busy():  # once the first run is committed, the small node's worker dies mid-run
        while len(store.statuses()) < 1:
            time.sleep(0.2)
        c.remove_node(small, allow_graceful=False)

    remover = threading.Thread(target=remove_when_busy, daemon=True)
    remover.start()
    counts = run_grid(configs, pool, store, pack=1, progress=False)
    remover.join(timeout=60)
    assert not remover.is_alive()
    rows = store.read_table("runs")[0].to_pylist()
    assert counts["ok"] == len(configs) and counts["lost"] == 0, counts
    assert sorted(r["run_id"] for r in rows) == sorted(cfg.run_id() for cfg in configs)  # each once, none twice
    assert all(r["status"] == "ok" for r in rows)
    import ray

    (node,) = [n for n in ray.nodes() if n["NodeID"] == small.node_id]
    assert not node["Alive"]  # the study finished on the node that was left
    assert {r["host"] for r in rows}  # committed by the driver, whichever node trained them

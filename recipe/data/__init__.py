"""Datasets: the in-memory offline data, our dataset folders, OG-MARL vaults (read, download, export)
and the tiers the project builds from its behaviour policies."""

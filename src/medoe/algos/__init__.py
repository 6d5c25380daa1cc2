"""Learning algorithms: PPO (IPPO / MAPPO)."""

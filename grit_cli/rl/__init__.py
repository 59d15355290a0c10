"""Teacher training (rsl-rl PPO), its run folders and the trained policy for inference."""

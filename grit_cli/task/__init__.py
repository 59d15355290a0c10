"""The grasping MDP: command, state, features, observations, rewards, the environment."""

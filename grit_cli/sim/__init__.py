"""Physics: the grasping scene and the backends that step it (mujoco.batch on CPU, MuJoCo Warp)."""

"""Trajectories (4-3-4, toppra, ruckig), collision model, grasps, OMPL planning, benchmarks."""

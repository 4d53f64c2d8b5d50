"""The figures behind `dsgnav scene plot` and `dsgnav plot ...`: floor plans, the reveal,
learning curves and trajectories (matplotlib, Agg backend, PNG files)."""

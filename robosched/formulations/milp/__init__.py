"""formulations/milp."""

"""formulations/cpsat."""

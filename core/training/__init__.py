"""How the shipped weights are made.  scikit-learn and scipy are used here only."""

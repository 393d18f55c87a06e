"""The dataset card: its text, plots and grasp gallery."""

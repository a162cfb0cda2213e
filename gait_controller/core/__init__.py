"""What the controller FMU carries: RBF network, reward, learner, random numbers, network bank, the
learner modes (paper, improved) and the gait measures (legs down, the stance bound)."""

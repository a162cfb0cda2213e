"""hexgait's gait generator: RBF network, reward, reinforcement learner, network bank, metrics."""

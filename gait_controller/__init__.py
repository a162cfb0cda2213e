"""hexgait's gait generator, in floors that import only downwards: ``core`` (network, reward,
learner, bank: what the controller FMU carries) < ``policy`` (rules, look-ahead, optimal gait) <
``training`` (learning loop, bank builders, C fast paths) < ``analysis`` (reproduce, sweep, figures)."""

"""The learned node selector: environment, features, policy,
decoding, baselines and training, as separate swappable pieces."""

"""The learned node selector (SPEC §5): environment, features, policy,
decoding, baselines and training, as separate swappable pieces."""

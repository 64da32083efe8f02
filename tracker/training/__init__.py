"""Training of the Siamese network (pytracking/OSTrack layout): sequences, pair sampling,
crop processing, augmentation, losses, an actor and the trainer."""

"""safestop."""

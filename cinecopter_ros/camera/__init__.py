"""Camera references of the flight plan's behaviours (thesis §5.2) and the speed cap they impose (§5.2.2)."""

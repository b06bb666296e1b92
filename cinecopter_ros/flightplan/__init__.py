"""Flight-plan model, file format, validation and preprocessing (thesis ch. 1 and §3.2)."""

"""One design, or many, through the simplified model; a design as a full-model system."""

"""The design space swept and ranked through the simplified model."""

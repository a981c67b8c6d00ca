"""Example robots."""

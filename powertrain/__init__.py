"""powertrain package."""

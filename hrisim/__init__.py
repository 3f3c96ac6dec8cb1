"""hrisim."""

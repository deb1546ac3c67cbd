"""Figures and reports (matplotlib; imported only by the report layer and the CLI)."""

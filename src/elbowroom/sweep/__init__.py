"""Sweeps: seeded suites of generated scenarios, every controller side by side, the results stored and summarised."""
